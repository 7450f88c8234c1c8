"""qrreader: one setup.py for pip (the .venv, console scripts) and for catkin_python_setup()."""
from setuptools import find_packages, setup

setup(
    name="qrreader",
    version="0.1.0",
    description="QR code detection with an OpenCL line scan and ZBar decoding (ROS 1 package and library)",
    license="BSD-3-Clause",
    packages=find_packages("src"),
    package_dir={"": "src"},
    python_requires=">=3.8",
    install_requires=[],  # pinned in requirements.txt / constraints.txt (numpy<2 for Debian's cv_bridge)
    entry_points={
        "console_scripts": [
            "qrreader = qrreader.cli:main",
            "qrreader-make-bag = qrreader.ros.bag:main",
        ],
    },
)

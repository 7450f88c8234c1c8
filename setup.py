"""qrreader: one setup.py for pip (a library and the `qrreader` command) and for catkin_python_setup().

    pip install .                 # the library, the CLI; the compiled CPU backend (Numba)
    pip install '.[pocl]'         # and OpenCL with PoCL's CPU driver (a GPU's driver brings its own ICD)
    pip install '.[bag]'          # and qrreader-make-bag without ROS (rosbags)

The OpenCL kernels go to <prefix>/share/qrreader/kernels (data_files), where backends/kernels.py looks, as
catkin's install puts them in its share folder (CMakeLists.txt). The .venv of tools/setup.sh installs the
pinned requirements.txt / constraints.txt first (numpy<2 for Debian's cv_bridge), then this with --no-deps.
"""
from glob import glob

from setuptools import find_packages, setup

setup(
    name="qrreader",
    version="0.2.0",
    description="Finds and reads every QR code in a frame: an OpenCL or compiled line scan, a QR grid decoder "
                "(ROS 1 package and library)",
    license="BSD-3-Clause",
    packages=find_packages("src"),
    package_dir={"": "src"},
    data_files=[("share/qrreader/kernels", sorted(glob("kernels/*.cl")))],
    python_requires=">=3.8",
    install_requires=[
        "numpy",
        "opencv-python-headless",
        "numba>=0.56",
        "pyzbar>=0.1.9",        # ZBar reads the crops whose grids do not decode; libzbar0 from the system
        "pillow",               # the CLI: images OpenCV refuses
        "tqdm",                 # the CLI's progress bar
        "pyyaml",               # the CLI's --camera-info
    ],
    extras_require={
        "pocl": ["pyopencl[pocl]>=2022.3"],
        "opencl": ["pyopencl>=2022.3"],
        "bag": ["rosbags>=0.9"],
    },
    entry_points={
        "console_scripts": [
            "qrreader = qrreader.cli:main",
            "qrreader-make-bag = qrreader.ros.bag:main",
        ],
    },
)

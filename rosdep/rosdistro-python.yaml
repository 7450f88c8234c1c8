# rosdep keys of package.xml that ros/rosdistro defines, copied verbatim from rosdep/python.yaml
# (https://github.com/ros/rosdistro, commit 8468e88ccd523427f9131e39d2af0938f1c298b2, 2026-08-22)
# so that test/ros/test_rosdep.py can check package.xml offline. Only the entries package.xml uses.
python3-numba:
  debian: [python3-numba]
  ubuntu: [python3-numba]
python3-numpy:
  alpine: [py3-numpy]
  arch: [python-numpy]
  debian: [python3-numpy]
  fedora: [python3-numpy]
  freebsd: [math/py-numpy]
  gentoo: [dev-python/numpy]
  nixos: [python3Packages.numpy]
  openembedded: [python3-numpy@openembedded-core]
  opensuse: [python3-numpy]
  rhel: ['python%{python3_pkgversion}-numpy']
  ubuntu: [python3-numpy]
python3-opencv:
  debian: [python3-opencv]
  fedora: [python3-opencv]
  gentoo: ['media-libs/opencv[python]']
  nixos: [python3Packages.opencv4]
  openembedded: [opencv@meta-oe]
  opensuse: [python3-opencv]
  rhel:
    '*': [python3-opencv]
    '7': null
    '8': null
  ubuntu: [python3-opencv]
python3-pil:
  alpine: [py3-pillow]
  arch: [python-pillow]
  debian: [python3-pil]
  fedora: [python3-pillow, python3-pillow-qt]
  freebsd: [graphics/py-pillow]
  gentoo: [dev-python/pillow]
  nixos: [python3Packages.pillow]
  openembedded: [python3-pillow@meta-python]
  opensuse: [python3-Pillow]
  osx:
    pip:
      packages: [Pillow]
  rhel: [python3-pillow]
  slackware:
    slackpkg:
      packages: [python3-pillow]
  ubuntu: [python3-pil]
python3-pyzbar:
  alpine: [py3-pyzbar]
  arch:
    pip:
      packages: [pyzbar]
  debian: [python3-pyzbar]
  fedora:
    pip:
      packages: [pyzbar]
  nixos: [python3Packages.pyzbar]
  opensuse:
    pip:
      packages: [pyzbar]
  osx:
    pip:
      packages: [pyzbar]
  rhel:
    pip:
      packages: [pyzbar]
  ubuntu:
    '*': [python3-pyzbar]
    focal: null
python3-pytest:
  alpine: [py3-pytest]
  arch: [python-pytest]
  debian: [python3-pytest]
  fedora: [python3-pytest]
  freebsd: [devel/py-pytest]
  gentoo: [dev-python/pytest]
  nixos: [python3Packages.pytest]
  openembedded: [python3-pytest@openembedded-core]
  opensuse: [python3-pytest]
  osx:
    pip:
      packages: [pytest]
  rhel: ['python%{python3_pkgversion}-pytest']
  ubuntu: [python3-pytest]
python3-rosbags-pip:
  debian:
    pip:
      packages: [rosbags]
  osx:
    pip:
      packages: [rosbags]
  ubuntu:
    pip:
      packages: [rosbags]
python3-segno:
  debian:
    '*': [python3-segno]
    buster: null
  nixos: [python3Packages.segno]
  ubuntu:
    '*': [python3-segno]
    bionic:
      pip:
        packages: [segno]
    focal:
      pip:
        packages: [segno]
python3-setuptools:
  alpine: [py3-setuptools]
  arch: [python-setuptools]
  debian: [python3-setuptools]
  fedora: [python3-setuptools]
  freebsd: [devel/py-setuptools]
  gentoo: [dev-python/setuptools]
  nixos: [python3Packages.setuptools]
  openembedded: [python3-setuptools@openembedded-core]
  opensuse: [python3-setuptools]
  osx:
    pip:
      packages: [setuptools]
  rhel: ['python%{python3_pkgversion}-setuptools']
  ubuntu: [python3-setuptools]
python3-tqdm:
  alpine: [py3-tqdm]
  debian: [python3-tqdm]
  fedora: [python3-tqdm]
  nixos: [python3Packages.tqdm]
  openembedded: [python3-tqdm@meta-python]
  osx:
    pip:
      packages: [tqdm]
  rhel: [python3-tqdm]
  ubuntu:
    '*': [python3-tqdm]
python3-yaml:
  alpine: [py3-yaml]
  arch: [python-yaml]
  debian: [python3-yaml]
  fedora: [python3-PyYAML]
  freebsd: [devel/py-pyyaml]
  gentoo: [dev-python/pyyaml]
  nixos: [python3Packages.pyyaml]
  openembedded: [python3-pyyaml@openembedded-core]
  opensuse: [python3-PyYAML]
  osx:
    pip:
      packages: [pyyaml]
  rhel: ['python%{python3_pkgversion}-yaml']
  ubuntu: [python3-yaml]

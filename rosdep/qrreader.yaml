# rosdep keys that package.xml uses and ros/rosdistro does not define (its rosdep/base.yaml and python.yaml
# had none for pyopencl or a PoCL driver at the commit named in rosdistro-python.yaml). Add this file as a
# rosdep source (README, "rosdep"):
#   echo "yaml file://$PWD/rosdep/qrreader.yaml" | sudo tee /etc/ros/rosdep/sources.list.d/10-qrreader.list
#   rosdep update
python3-pyopencl:
  debian: [python3-pyopencl]
  fedora: [python3-pyopencl]
  ubuntu:
    '*': [python3-pyopencl]
    focal:
      pip:
        packages: [pyopencl]
  osx:
    pip:
      packages: [pyopencl]
# An OpenCL device on the CPU for machines without a GPU driver (the node falls back to NumPy without one).
pocl-opencl-icd:
  debian: [pocl-opencl-icd]
  fedora: [pocl]
  ubuntu: [pocl-opencl-icd]

// Deliberately broken OpenCL C: the tests that check the fallback when the program fails to build copy it
// over kernels/threshold.cl in a temporary kernel folder.
__kernel void box_rows( { this is not OpenCL C

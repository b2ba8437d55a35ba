//! CPU reference of every kernel, in f64: the ground truth the GPU kernels are tested against.
//! One module per kernel, named as the kernel's `.wgsl` file and host struct.

pub mod prefix_sum;
pub mod radix_sort;

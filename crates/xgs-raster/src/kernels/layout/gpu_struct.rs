//! The `gpu_struct!` macro that gives a struct one definition for Rust and WGSL, and the WGSL
//! spelling of the field types it allows.

/// WGSL spelling of a Rust field type.
pub trait WgslType {
    /// The type as WGSL spells it.
    const WGSL: &'static str;
}

impl WgslType for f32 {
    const WGSL: &'static str = "f32";
}
impl WgslType for u32 {
    const WGSL: &'static str = "u32";
}
impl WgslType for i32 {
    const WGSL: &'static str = "i32";
}
impl WgslType for [f32; 4] {
    const WGSL: &'static str = "vec4<f32>";
}
impl WgslType for [u32; 4] {
    const WGSL: &'static str = "vec4<u32>";
}
impl WgslType for [[f32; 4]; 4] {
    const WGSL: &'static str = "mat4x4<f32>";
}

/// A struct with one definition for Rust (`#[repr(C)]`, `Pod`) and WGSL.
///
/// Only scalars and 16-byte vectors are allowed, so C and WGSL rules give the same layout when
/// fields are ordered sensibly; the test proves it.
macro_rules! gpu_struct {
    ($(#[$meta:meta])* pub struct $name:ident { $($(#[$fmeta:meta])* pub $field:ident : $ty:ty),* $(,)? }) => {
        $(#[$meta])*
        #[repr(C)]
        #[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
        pub struct $name { $($(#[$fmeta])* pub $field: $ty),* }

        impl $name {
            /// The WGSL declaration of this struct.
            pub fn wgsl() -> String {
                let mut s = format!("struct {} {{\n", stringify!($name));
                $( s.push_str(&format!("    {}: {},\n", stringify!($field), <$ty as $crate::kernels::layout::WgslType>::WGSL)); )*
                s.push_str("}\n");
                s
            }

            /// `(field, byte offset)` of every member, as Rust lays it out.
            #[allow(dead_code)]
            pub fn rust_offsets() -> Vec<(&'static str, usize)> {
                vec![$((stringify!($field), core::mem::offset_of!($name, $field))),*]
            }
        }
    };
}

//! Reference of the spherical-harmonics colour kernel: the real SH basis of degree 0..=3 with
//! 3DGS's constants and signs (`computeColorFromSH`), its colour, and the colour's backward.
//!
//! The basis is written as polynomials in the unit direction's `x, y, z`; the backward
//! differentiates those polynomials, and the caller chains through the direction's
//! normalisation.

/// Degree-0 basis constant.
pub const C0: f64 = 0.282_094_791_773_878_14;
/// Degree-1 basis constant.
pub const C1: f64 = 0.488_602_511_902_919_9;
/// Degree-2 basis constants, in 3DGS's order.
pub const C2: [f64; 5] = [
    1.092_548_430_592_079_2,
    -1.092_548_430_592_079_2,
    0.315_391_565_252_520_05,
    -1.092_548_430_592_079_2,
    0.546_274_215_296_039_6,
];
/// Degree-3 basis constants, in 3DGS's order.
pub const C3: [f64; 7] = [
    -0.590_043_589_926_643_5,
    2.890_611_442_640_554,
    -0.457_045_799_464_465_8,
    0.373_176_332_590_115_4,
    -0.457_045_799_464_465_8,
    1.445_305_721_320_277,
    -0.590_043_589_926_643_5,
];

/// Basis values `Y_k(d)` (first `(degree + 1)²` meaningful) and their gradients w.r.t. `d`.
pub fn basis(degree: u32, d: [f64; 3]) -> ([f64; 16], [[f64; 3]; 16]) {
    let [x, y, z] = d;
    let mut v = [0.0; 16];
    let mut g = [[0.0; 3]; 16];
    v[0] = C0;
    if degree >= 1 {
        v[1] = -C1 * y;
        g[1] = [0.0, -C1, 0.0];
        v[2] = C1 * z;
        g[2] = [0.0, 0.0, C1];
        v[3] = -C1 * x;
        g[3] = [-C1, 0.0, 0.0];
    }
    let (xx, yy, zz) = (x * x, y * y, z * z);
    if degree >= 2 {
        v[4] = C2[0] * x * y;
        g[4] = [C2[0] * y, C2[0] * x, 0.0];
        v[5] = C2[1] * y * z;
        g[5] = [0.0, C2[1] * z, C2[1] * y];
        v[6] = C2[2] * (2.0 * zz - xx - yy);
        g[6] = [-2.0 * C2[2] * x, -2.0 * C2[2] * y, 4.0 * C2[2] * z];
        v[7] = C2[3] * x * z;
        g[7] = [C2[3] * z, 0.0, C2[3] * x];
        v[8] = C2[4] * (xx - yy);
        g[8] = [2.0 * C2[4] * x, -2.0 * C2[4] * y, 0.0];
    }
    if degree >= 3 {
        let c = &C3;
        v[9] = c[0] * y * (3.0 * xx - yy);
        g[9] = [c[0] * 6.0 * x * y, c[0] * (3.0 * xx - 3.0 * yy), 0.0];
        v[10] = c[1] * x * y * z;
        g[10] = [c[1] * y * z, c[1] * x * z, c[1] * x * y];
        v[11] = c[2] * y * (4.0 * zz - xx - yy);
        g[11] = [
            c[2] * -2.0 * x * y,
            c[2] * (4.0 * zz - xx - 3.0 * yy),
            c[2] * 8.0 * y * z,
        ];
        v[12] = c[3] * z * (2.0 * zz - 3.0 * xx - 3.0 * yy);
        g[12] = [
            c[3] * -6.0 * x * z,
            c[3] * -6.0 * y * z,
            c[3] * (6.0 * zz - 3.0 * xx - 3.0 * yy),
        ];
        v[13] = c[4] * x * (4.0 * zz - xx - yy);
        g[13] = [
            c[4] * (4.0 * zz - 3.0 * xx - yy),
            c[4] * -2.0 * x * y,
            c[4] * 8.0 * x * z,
        ];
        v[14] = c[5] * z * (xx - yy);
        g[14] = [c[5] * 2.0 * x * z, c[5] * -2.0 * y * z, c[5] * (xx - yy)];
        v[15] = c[6] * x * (xx - 3.0 * yy);
        g[15] = [c[6] * (3.0 * xx - 3.0 * yy), c[6] * -6.0 * x * y, 0.0];
    }
    (v, g)
}

/// `Σ_k Y_k(d)·coeffs[k]` per channel, before the `+ 0.5` and the clamp.
pub fn eval(degree: u32, coeffs: &[[f64; 3]], d: [f64; 3]) -> [f64; 3] {
    let (y, _) = basis(degree, d);
    let mut out = [0.0; 3];
    for (yk, ck) in y.iter().zip(coeffs) {
        for (o, c) in out.iter_mut().zip(ck) {
            *o += yk * c;
        }
    }
    out
}

/// Backward of [`eval`]: given `dL/d(sum)` per channel, adds `dL/dcoeffs` into `g_coeffs`
/// and returns `dL/dd`.
pub fn eval_backward(
    degree: u32,
    coeffs: &[[f64; 3]],
    d: [f64; 3],
    g_sum: [f64; 3],
    g_coeffs: &mut [[f64; 3]],
) -> [f64; 3] {
    let (y, gy) = basis(degree, d);
    let mut g_d = [0.0; 3];
    for (k, (ck, gk)) in coeffs.iter().zip(g_coeffs.iter_mut()).enumerate() {
        let mut along = 0.0;
        for ch in 0..3 {
            gk[ch] += y[k] * g_sum[ch];
            along += ck[ch] * g_sum[ch];
        }
        for (gd, gyk) in g_d.iter_mut().zip(&gy[k]) {
            *gd += along * gyk;
        }
    }
    g_d
}

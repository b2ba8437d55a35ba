// Applies a pose step on the GPU: T_cw ← exp((ρ, k·θ))·T_cw, then (ρ, θ) ← 0, so the next
// tracking iteration's gradient is again taken at τ = 0 (as MonoGS does) and nothing is read
// back. The rotation is re-orthonormalised each step so f32 drift cannot build up.
// τ buffer (8 floats): [0..3] ρ, [3..6] θ (zeroed here); [6] the rotation scale k, an input
// kept as it is (0 or negative reads as 1, so callers writing zeros get the plain step; it
// lets one Adam learning rate serve translation, lr, and rotation, k·lr); [7] an output: the
// applied step's norm ‖(ρ, k·θ)‖, for the tracker's convergence test.
// Reference: crates/xgs-raster/src/reference/pose_update.rs (pose_update_scaled).

@group(0) @binding(0) var<storage, read_write> camera: CameraPose;
// (ρ, θ, k, ‖step‖): see the header.
@group(0) @binding(1) var<storage, read_write> tau: array<f32>;

fn skew(v: vec3<f32>) -> mat3x3<f32> {
    // Columns of [v]×.
    return mat3x3<f32>(vec3<f32>(0.0, v.z, -v.y), vec3<f32>(-v.z, 0.0, v.x), vec3<f32>(v.y, -v.x, 0.0));
}

@compute @workgroup_size(1)
fn main() {
    let rho = vec3<f32>(tau[0], tau[1], tau[2]);
    let k_in = tau[6];
    let scale = select(1.0, k_in, k_in > 0.0);
    let theta = scale * vec3<f32>(tau[3], tau[4], tau[5]);
    let t2 = dot(theta, theta);
    let t1 = sqrt(t2);
    // sinθ/θ, (1 − cosθ)/θ², (θ − sinθ)/θ³ — by series near 0.
    var a = 1.0 - t2 / 6.0;
    var b = 0.5 - t2 / 24.0;
    var c = 1.0 / 6.0 - t2 / 120.0;
    if (t1 > 1e-3) {
        a = sin(t1) / t1;
        b = (1.0 - cos(t1)) / t2;
        c = (t1 - sin(t1)) / (t2 * t1);
    }
    let k = skew(theta);
    let k2 = k * k;
    let id = mat3x3<f32>(vec3<f32>(1.0, 0.0, 0.0), vec3<f32>(0.0, 1.0, 0.0), vec3<f32>(0.0, 0.0, 1.0));
    let r_step = id + a * k + b * k2;
    let t_step = (id + b * k + c * k2) * rho;
    let r0 = mat3x3<f32>(camera.view[0].xyz, camera.view[1].xyz, camera.view[2].xyz);
    let r1 = r_step * r0;
    let t_new = r_step * camera.view[3].xyz + t_step;
    let c0 = normalize(r1[0]);
    let c1 = normalize(r1[1] - dot(r1[1], c0) * c0);
    let c2 = cross(c0, c1);
    camera.view = mat4x4<f32>(vec4<f32>(c0, 0.0), vec4<f32>(c1, 0.0), vec4<f32>(c2, 0.0), vec4<f32>(t_new, 1.0));
    let r = mat3x3<f32>(c0, c1, c2);
    camera.center = vec4<f32>(-(transpose(r) * t_new), 0.0);
    tau[7] = sqrt(dot(rho, rho) + t2);
    for (var i = 0u; i < 6u; i++) {
        tau[i] = 0.0;
    }
}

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

@compute @workgroup_size(1)
fn main() {
    let rho = vec3<f32>(tau[0], tau[1], tau[2]);
    let k_in = tau[6];
    let scale = select(1.0, k_in, k_in > 0.0);
    let theta = scale * vec3<f32>(tau[3], tau[4], tau[5]);
    let view = orthonormal(se3_exp(rho, theta) * camera.view);
    camera.view = view;
    let r = mat3x3<f32>(view[0].xyz, view[1].xyz, view[2].xyz);
    camera.center = vec4<f32>(-(transpose(r) * view[3].xyz), 0.0);
    tau[7] = sqrt(dot(rho, rho) + dot(theta, theta));
    for (var i = 0u; i < 6u; i++) {
        tau[i] = 0.0;
    }
}

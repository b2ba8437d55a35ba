//! The CPU profile: the configuration `xgs run` uses when the adapter is a CPU (Mesa's
//! lavapipe), where every kernel runs on the host's cores and an iteration costs what a GPU
//! spends on hundreds. Fewer mapping and refinement iterations, so that the built-in scene
//! finishes in minutes; tracking keeps its iteration cap (its convergence test ends it early)
//! and the map keeps its resolution. Tracking waits for settled maps: on a CPU the two
//! threads share the same cores, so overlapping them buys no time, and tracking against maps
//! still being fitted cost accuracy (the README's scene, lavapipe, 2026-12-24: ATE 0.96 cm
//! and mIoU 0.87 with the GPU's overlapped schedule, 0.57 cm and 0.94 with settled maps, 47 s
//! either way).

use super::slam::{ScheduleConfig, SlamConfig};
use xgs_raster::wgpu;

/// Mapping iterations per keyframe of the CPU profile (GPU default: 150).
pub const CPU_MAPPING_ITERATIONS: u32 = 30;
/// Iterations on the first keyframe (GPU default: 1050).
pub const CPU_INITIAL_ITERATIONS: u32 = 150;
/// Semantic-only iterations per keyframe (GPU default: 50).
pub const CPU_SEMANTIC_ITERATIONS: u32 = 15;
/// End-of-run colour refinement (GPU default: 1000; fr1/xyz at 160×120: 200 gives +0.15 dB
/// non-keyframe PSNR over 100 for about 14 s more).
pub const CPU_COLOR_REFINEMENT_ITERATIONS: u32 = 200;

/// `cfg` with the CPU profile's iteration counts, each only ever lowered (a configuration
/// that already asks for fewer keeps its own).
pub fn cpu_profile(cfg: &SlamConfig) -> SlamConfig {
    let mut c = cfg.clone();
    let m = &mut c.mapping;
    m.iterations = m.iterations.min(CPU_MAPPING_ITERATIONS);
    m.initial_iterations = m.initial_iterations.min(CPU_INITIAL_ITERATIONS);
    m.semantic_iterations = m.semantic_iterations.min(CPU_SEMANTIC_ITERATIONS);
    c.color_refinement_iterations = c
        .color_refinement_iterations
        .min(CPU_COLOR_REFINEMENT_ITERATIONS);
    c.schedule = ScheduleConfig {
        min_iterations: c.schedule.min_iterations,
        ..ScheduleConfig::settled()
    };
    c
}

/// The keys the profile changed from `before` to `after`, as `key = old → new` items.
pub fn profile_changes(before: &SlamConfig, after: &SlamConfig) -> Vec<String> {
    let pairs = [
        (
            "mapping.iterations",
            before.mapping.iterations,
            after.mapping.iterations,
        ),
        (
            "mapping.initial_iterations",
            before.mapping.initial_iterations,
            after.mapping.initial_iterations,
        ),
        (
            "mapping.semantic_iterations",
            before.mapping.semantic_iterations,
            after.mapping.semantic_iterations,
        ),
        (
            "color_refinement_iterations",
            before.color_refinement_iterations,
            after.color_refinement_iterations,
        ),
    ];
    let mut changes: Vec<String> = pairs
        .iter()
        .filter(|(_, a, b)| a != b)
        .map(|(k, a, b)| format!("{k} {a} → {b}"))
        .collect();
    if before.schedule != after.schedule {
        changes.push("schedule: settled maps only".into());
    }
    changes
}

/// Whether the adapter runs on the CPU (lavapipe / llvmpipe, SwiftShader, WARP).
pub fn is_cpu_adapter(info: &wgpu::AdapterInfo) -> bool {
    is_cpu_device(info.device_type)
}

pub use xgs_raster::gpu::is_cpu_device;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_profile_lowers_iterations_settles_the_schedule_and_keeps_the_rest() {
        let d = SlamConfig::default();
        let c = cpu_profile(&d);
        assert!(c.mapping.iterations < d.mapping.iterations);
        assert!(c.mapping.initial_iterations < d.mapping.initial_iterations);
        assert!(c.color_refinement_iterations < d.color_refinement_iterations);
        c.validate().expect("the profile is a valid configuration");
        // Settled maps only: on a CPU the threads share the cores.
        assert_eq!(c.schedule.max_lag, 0);
        assert_eq!(c.schedule.initial_lag, 0);
        assert!(!c.schedule.track_during_insertion);
        assert_eq!(c.schedule.target_fps, 0.0);
        let mut rest = c.clone();
        rest.mapping = d.mapping.clone();
        rest.color_refinement_iterations = d.color_refinement_iterations;
        rest.schedule = d.schedule.clone();
        assert_eq!(rest, d, "only iteration counts and the schedule change");
        assert_eq!(profile_changes(&d, &c).len(), 5);
        assert!(profile_changes(&c, &c).is_empty());
        // Already below the profile: kept.
        let mut low = d.clone();
        low.mapping.iterations = 5;
        assert_eq!(cpu_profile(&low).mapping.iterations, 5);
    }

    #[test]
    fn cpu_adapters_are_told_apart() {
        assert!(is_cpu_device(wgpu::DeviceType::Cpu));
        for t in [
            wgpu::DeviceType::DiscreteGpu,
            wgpu::DeviceType::IntegratedGpu,
            wgpu::DeviceType::VirtualGpu,
            wgpu::DeviceType::Other,
        ] {
            assert!(!is_cpu_device(t), "{t:?}");
        }
    }
}

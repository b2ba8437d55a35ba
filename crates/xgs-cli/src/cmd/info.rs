//! `xgs info`: the adapters wgpu sees, and the features and limits xgs uses on each.

use xgs_raster::gpu::{adapters, describe};
use xgs_raster::wgpu;

pub fn run(adapter: Option<&str>) -> anyhow::Result<()> {
    let all = adapters();
    if all.is_empty() {
        anyhow::bail!("{}", xgs_raster::GpuError::NoAdapter);
    }
    let chosen = xgs_raster::GpuContext::new(adapter)
        .ok()
        .map(|g| g.info.name.clone());
    for a in &all {
        let info = a.get_info();
        let mark = if Some(&info.name) == chosen.as_ref() {
            "* "
        } else {
            "  "
        };
        crate::outln!("{mark}{}", describe(&info))?;
        let f = a.features();
        let has = |x: wgpu::Features| if f.contains(x) { "yes" } else { "no" };
        crate::outln!(
            "    f32 atomics: {}  subgroups: {}  timestamps: {}",
            has(wgpu::Features::SHADER_FLOAT32_ATOMIC),
            has(wgpu::Features::SUBGROUP),
            has(wgpu::Features::TIMESTAMP_QUERY)
        )?;
        let l = a.limits();
        crate::outln!(
            "    max storage buffer {} MiB, storage buffers/stage {}, workgroup memory {} KiB, invocations/workgroup {}, subgroup size {}..{}",
            l.max_storage_buffer_binding_size >> 20,
            l.max_storage_buffers_per_shader_stage,
            l.max_compute_workgroup_storage_size >> 10,
            l.max_compute_invocations_per_workgroup,
            a.get_info().subgroup_min_size,
            a.get_info().subgroup_max_size,
        )?;
    }
    crate::outln!(
        "(* = the adapter xgs picks; override with --adapter NAME or ${})",
        xgs_raster::gpu::ADAPTER_ENV
    )?;
    Ok(())
}

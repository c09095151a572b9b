//! The WGSL validated by naga (no GPU needed), and the layout structs of
//! `src/layout.rs` against their WGSL twins.

use naga::valid::{Capabilities, ValidationFlags, Validator};

fn parse(name: &str, src: &str) -> (naga::Module, naga::valid::ModuleInfo) {
    let module = naga::front::wgsl::parse_str(src)
        .unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(src)));
    // No optional capability: the shaders must run on any WebGPU-class device.
    let info = Validator::new(ValidationFlags::all(), Capabilities::empty())
        .validate(&module)
        .unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(src)));
    (module, info)
}

#[test]
fn every_shader_parses_and_validates() {
    for (name, src, entries) in [
        (
            "raster",
            lightmesh_gpu::RASTER_WGSL,
            &["vs", "fs_gbuffer", "fs_shadow"][..],
        ),
        (
            "lmm1",
            lightmesh_gpu::LMM1_WGSL,
            &[
                "touch",
                "dispatch_args",
                "fill_bricks",
                "fill_fallback",
                "shade",
                "fill_bricks_rays",
                "retrace_bricks",
            ][..],
        ),
        (
            "trace rays",
            lightmesh_gpu::TRACE_RAYS_WGSL,
            &["closest_rays", "any_rays"][..],
        ),
    ] {
        let (module, _) = parse(name, src);
        let found: Vec<&str> = module
            .entry_points
            .iter()
            .map(|e| e.name.as_str())
            .collect();
        for e in entries {
            assert!(found.contains(e), "{name}: no entry point {e} in {found:?}");
        }
    }
}

#[test]
fn layout_structs_match_their_wgsl_twins() {
    let (module, _) = parse("lmm1", lightmesh_gpu::LMM1_WGSL);
    let ctx = module.to_ctx();
    for (name, size, members) in lightmesh_gpu::layout::layouts() {
        let ty = module
            .types
            .iter()
            .find(|(_, t)| t.name.as_deref() == Some(name))
            .unwrap_or_else(|| panic!("no WGSL struct {name}"))
            .1;
        let naga::TypeInner::Struct {
            members: wgsl,
            span,
        } = &ty.inner
        else {
            panic!("{name} is not a struct in WGSL");
        };
        assert_eq!(*span as usize, size, "size of {name}");
        assert_eq!(wgsl.len(), members.len(), "members of {name}");
        for (w, (m, offset, msize)) in wgsl.iter().zip(&members) {
            assert_eq!(w.name.as_deref(), Some(*m), "member order of {name}");
            assert_eq!(w.offset as usize, *offset, "offset of {name}.{m}");
            let wsize = module.types[w.ty].inner.size(ctx) as usize;
            assert_eq!(wsize, *msize, "size of {name}.{m}");
        }
    }
}

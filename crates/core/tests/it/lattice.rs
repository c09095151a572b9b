//! The storage-free lattice ([`Lattice`]) is the mesh's own, and the light
//! mesh's settings name their errors by [`MeshParam`].

use std::sync::Arc;

use lightmesh_core::lightmesh::{Lattice, MeshParam};
use lightmesh_core::prelude::*;

/// A ground quad and a sphere under two lights of different radii.
fn scene(light_mesh: LightMeshSettings) -> Scene {
    let ground = TriangleMesh::new(
        vec![
            Vec3::new(-4.0, 0.0, -4.0),
            Vec3::new(-4.0, 0.0, 4.0),
            Vec3::new(4.0, 0.0, 4.0),
            Vec3::new(4.0, 0.0, -4.0),
        ],
        vec![[0, 1, 2], [0, 2, 3]],
    );
    let mut lights = vec![
        Light::point(Vec3::new(1.0, 5.0, 0.0), Vec3::ONE, 20.0),
        Light::point(Vec3::new(-2.0, 4.0, 1.0), Vec3::ONE, 10.0),
    ];
    lights[0].radius = Some(0.3);
    lights[1].radius = Some(0.05);
    Scene {
        name: "lattice".into(),
        camera: Camera {
            position: Vec3::new(0.0, 3.0, 8.0),
            look_at: Vec3::ZERO,
            up: Vec3::Y,
            hfov_deg: 50.0,
            width: 32,
            height: 24,
        },
        background: Vec3::ZERO,
        max_depth: 3,
        materials: vec![Material::diffuse("white", Vec3::ONE)],
        objects: vec![
            Object {
                name: "ground".into(),
                shape: Shape::Mesh(Arc::new(ground)),
                material: 0,
                world_from_object: Affine3A::IDENTITY,
            },
            Object {
                name: "ball".into(),
                shape: Shape::Sphere(Sphere {
                    center: Vec3::new(0.0, 1.0, 0.0),
                    radius: 0.8,
                }),
                material: 0,
                world_from_object: Affine3A::IDENTITY,
            },
        ],
        lights,
        soft_light_radius: None,
        light_mesh,
    }
}

fn same_levels(a: &[lightmesh_core::lightmesh::Level], b: &[lightmesh_core::lightmesh::Level]) {
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(b) {
        assert_eq!(x.name, y.name);
        assert_eq!(x.bounds, y.bounds);
        assert_eq!(x.params, y.params);
        assert_eq!(x.dims(), y.dims());
        assert_eq!(x.point([1, 2, 3]), y.point([1, 2, 3]));
    }
}

#[test]
fn the_lattice_is_the_meshs_own_for_every_kind_of_mesh() {
    let region = MeshRegion {
        name: "near the ball".into(),
        bounds: Aabb::new(Vec3::new(-1.0, 0.0, -1.0), Vec3::new(1.0, 2.0, 1.0)),
        step: Some(0.05),
        k: None,
        penumbra: None,
    };
    let kinds = [
        LightMeshSettings::default(),
        LightMeshSettings {
            adaptive: Some(false),
            ..Default::default()
        },
        LightMeshSettings {
            regions: vec![region.clone()],
            ..Default::default()
        },
        LightMeshSettings {
            adaptive: Some(false),
            penumbra: Some(0.4),
            regions: vec![region],
            ..Default::default()
        },
    ];
    for settings in kinds {
        let s = scene(settings);
        let mesh = LightMesh::for_scene(&s).unwrap();
        let lattice = Lattice::for_scene_with(&s, &s.light_mesh).unwrap();
        same_levels(lattice.levels(), mesh.levels());
        same_levels(lattice.lattices(), mesh.lattices());
        assert_eq!(lattice.outer(), mesh.outer());
        let paper = LightMesh::paper_for_scene(&s).unwrap();
        same_levels(
            Lattice::paper_for_scene(&s).unwrap().levels(),
            paper.levels(),
        );
    }
}

#[test]
fn each_outer_setting_names_its_errors_by_its_param() {
    let bad = |p: MeshParam| {
        let mut m = LightMeshSettings::default();
        match p {
            MeshParam::Step => m.step = Some(-1.0),
            MeshParam::K => m.k = Some(f32::NAN),
            MeshParam::Penumbra => m.penumbra = Some(0.0),
            MeshParam::Bounds => m.bounds = Some(Aabb::new(Vec3::ONE, Vec3::ZERO)),
            MeshParam::Levels => m.levels = Some(0),
        }
        m
    };
    for p in MeshParam::ALL {
        let e = bad(p).validate().unwrap_err();
        assert_eq!(MeshParam::of(&e), Some(p), "{e}");
        // The same error from the lattice, which checks before resolving.
        let e = Lattice::resolve(&bad(p), scene(Default::default()).bounds())
            .err()
            .unwrap();
        assert_eq!(MeshParam::of(&e), Some(p), "{e}");
    }
    // A region's error is not the outer level's.
    let e = LightMeshSettings {
        regions: vec![MeshRegion {
            name: "r".into(),
            bounds: Aabb::new(Vec3::ZERO, Vec3::ONE),
            step: Some(-1.0),
            k: None,
            penumbra: None,
        }],
        ..Default::default()
    }
    .validate()
    .unwrap_err();
    assert_eq!(MeshParam::of(&e), None, "{e}");
}

#[test]
fn a_lattice_too_fine_for_the_box_is_refused_naming_the_step() {
    let s = scene(LightMeshSettings {
        step: Some(1e-6),
        ..Default::default()
    });
    let e = Lattice::for_scene_with(&s, &s.light_mesh).err().unwrap();
    assert_eq!(MeshParam::of(&e), Some(MeshParam::Step), "{e}");
}

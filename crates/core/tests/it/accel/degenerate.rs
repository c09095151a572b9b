//! Degenerate inputs: zero-area and identical triangles, NaN and huge coordinates, rays in face
//! planes, deep nesting.

use super::*;

#[test]
fn zero_area_triangles_and_coincident_vertices_match_brute_force() {
    let mut rng = Rng::new(40);
    let mut mesh = triangle_soup(&mut rng, 400, 3.0, 1.0);
    let base = mesh.positions.len() as u32;
    for k in 0..400u32 {
        let a = rng.vec_range(-3.0, 3.0);
        let b = a + rng.unit_vector();
        match k % 4 {
            // Collinear.
            0 => mesh.positions.extend([a, b, a + (b - a) * 2.0]),
            // Two vertices coincide.
            1 => mesh.positions.extend([a, a, b]),
            // All three coincide.
            2 => mesh.positions.extend([a, a, a]),
            // Collinear along an axis (zero extent on two axes).
            _ => mesh.positions.extend([a, a + Vec3::X, a + Vec3::X * 3.0]),
        }
        let i = base + 3 * k;
        mesh.indices.push([i, i + 1, i + 2]);
    }
    // Index-level degeneracy: the same vertex used three times.
    mesh.indices.extend((0..50).map(|k| [k, k, k]));
    let mesh = Arc::new(mesh);
    let scene = geometry_scene(vec![mesh_object(
        "degenerate",
        &mesh,
        0,
        Affine3A::IDENTITY,
    )]);
    scene.validate().expect("degenerate geometry is legal");
    let rays = rays_for(&scene, &mut rng, 1500);
    let hits = check_all("degenerate", &scene, &rays);
    assert!(hits > 100, "{hits}");
    // Rays aimed exactly at a zero-area triangle can hit it (the sheared 2D
    // projection rounds to a sliver); its shading point must still be sound:
    // finite, with a unit normal facing the ray.
    let accel = SceneAccel::build(&scene);
    let tracer = Whitted::new(&scene, &accel);
    for r in &rays {
        if let Some(h) = accel.intersect(r, f32::INFINITY) {
            let sp = tracer.shading_point(r, &h);
            assert!(sp.p.is_finite() && sp.rv.is_finite(), "{sp:?}");
            assert!((sp.n_geom.length() - 1.0).abs() < 1e-4, "{sp:?}");
            assert!((sp.n.length() - 1.0).abs() < 1e-4, "{sp:?}");
            assert!(sp.n_geom.dot(r.d) <= 0.0, "{sp:?}");
        }
    }
}

#[test]
fn identical_centroids_force_median_splits() {
    // Every triangle's box is symmetric about the origin: vertices a, -a and a
    // point inside the box of those two.
    let mut rng = Rng::new(50);
    let mut positions = Vec::new();
    let mut indices = Vec::new();
    for k in 0..3000u32 {
        let a = rng.vec_range(-2.0, 2.0);
        let b = a * Vec3::new(
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
        );
        positions.extend([a, -a, b]);
        indices.push([3 * k, 3 * k + 1, 3 * k + 2]);
    }
    let mesh = TriangleMesh::new(positions, indices);
    for p in 0..mesh.indices.len() as u32 {
        assert_eq!(mesh.triangle_bounds(p).center(), Vec3::ZERO, "precondition");
    }
    let mesh = Arc::new(mesh);
    let scene = geometry_scene(vec![mesh_object("star", &mesh, 0, Affine3A::IDENTITY)]);
    let rays = rays_for(&scene, &mut rng, 300);
    let hits = check_all("identical centroids", &scene, &rays);
    assert!(hits > 100, "{hits}");
}

#[test]
fn many_identical_triangles_match_brute_force() {
    let n = 20_000;
    let v = [
        Vec3::new(-1.0, -1.0, 0.2),
        Vec3::new(1.0, -1.0, -0.2),
        Vec3::new(0.0, 1.0, 0.0),
    ];
    let mesh = Arc::new(TriangleMesh::new(v.to_vec(), vec![[0, 1, 2]; n]));
    let scene = geometry_scene(vec![mesh_object("copies", &mesh, 0, Affine3A::IDENTITY)]);
    let accel = SceneAccel::build(&scene);
    accel.validate().unwrap();
    let bvh_nodes = accel.instances[0].blas.clone();
    let Blas::Mesh(m) = bvh_nodes else {
        unreachable!()
    };
    // Median splits of equal boxes: leaves of two to BLOCK copies.
    assert!(
        (n / lightmesh_core::accel::BLOCK..=n / 2).contains(&m.blocks.len()),
        "{} blocks",
        m.blocks.len()
    );
    let mut rng = Rng::new(60);
    let rays = rays_for(&scene, &mut rng, 150);
    assert!(check_all("identical triangles", &scene, &rays) > 20);
    let hit = accel
        .intersect(&Ray::new(Vec3::new(0.0, 0.0, 3.0), -Vec3::Z), f32::INFINITY)
        .unwrap();
    assert!((hit.t - 3.0).abs() < 1e-5 && (hit.prim as usize) < n);
}

#[test]
fn exponentially_spaced_triangles_stay_within_the_stack() {
    // Positions growing geometrically tempt the SAH into a deep, unbalanced tree.
    let mut positions = Vec::new();
    let mut indices = Vec::new();
    for k in 0..4000u32 {
        let x = 1.003f32.powi(k as i32) - 1.0;
        let s = 0.001 + x * 0.001;
        positions.extend([
            Vec3::new(x, 0.0, 0.0),
            Vec3::new(x + s, 0.0, 0.0),
            Vec3::new(x, s, s),
        ]);
        indices.push([3 * k, 3 * k + 1, 3 * k + 2]);
    }
    let mesh = Arc::new(TriangleMesh::new(positions, indices));
    let scene = geometry_scene(vec![mesh_object("line", &mesh, 0, Affine3A::IDENTITY)]);
    let mut rng = Rng::new(70);
    let mut rays = rays_for(&scene, &mut rng, 300);
    // And rays that start near a triangle and cross it.
    let n = Vec3::new(0.0, 1.0, -1.0).normalize();
    for p in (0..4000).step_by(7) {
        let [a, b, c] = mesh.triangle(p);
        let s = (b - a).length();
        let o = (a + b + c) / 3.0 + n * s + rng.unit_vector() * (0.1 * s);
        rays.push(Ray::new(o, ((a + b + c) / 3.0 - o).normalize()));
    }
    let hits = check_all("exponential", &scene, &rays);
    assert!(hits > 500, "{hits}");
}

#[test]
fn nan_and_infinite_inputs_do_not_panic_the_build() {
    let mut rng = Rng::new(80);
    let mut mesh = triangle_soup(&mut rng, 500, 3.0, 1.0);
    let bad = [
        Vec3::NAN,
        Vec3::new(0.0, f32::NAN, 0.0),
        Vec3::new(f32::INFINITY, 0.0, 0.0),
        Vec3::new(0.0, 0.0, f32::NEG_INFINITY),
    ];
    // Poison one vertex of every fifth triangle (vertices are not shared).
    let mut poisoned = Vec::new();
    for t in (0..mesh.indices.len()).step_by(5) {
        let v = mesh.indices[t][t % 3] as usize;
        mesh.positions[v] = bad[(t / 5) % bad.len()];
        poisoned.push(t);
    }
    // An all-NaN mesh, a sphere with a NaN radius, and an object placed by a NaN transform.
    let all_nan = Arc::new(TriangleMesh::new(vec![Vec3::NAN; 3], vec![[0, 1, 2]; 7]));
    let mesh = Arc::new(mesh);
    let nan_xf = Affine3A::from_translation(Vec3::new(f32::NAN, 0.0, 0.0));
    let scene = geometry_scene(vec![
        mesh_object("poisoned", &mesh, 0, Affine3A::IDENTITY),
        mesh_object("all nan", &all_nan, 0, Affine3A::IDENTITY),
        sphere_object("nan radius", Vec3::ZERO, f32::NAN, 0, Affine3A::IDENTITY),
        mesh_object("nan transform", &mesh, 0, nan_xf),
        sphere_object("inf centre", Vec3::INFINITY, 1.0, 0, Affine3A::IDENTITY),
    ]);
    assert!(scene.validate().is_err(), "Scene::validate rejects these");
    let accel = SceneAccel::build(&scene);
    accel
        .validate()
        .unwrap_or_else(|e| panic!("the structure over the finite part is sound: {e}"));

    // The accelerator sees exactly the finite triangles: compare with a scene
    // in which the poisoned triangles are replaced by points (never hit).
    let mut clean = (*mesh).clone();
    for &t in &poisoned {
        let keep = clean.indices[t][(t + 1) % 3];
        clean.indices[t] = [keep; 3];
    }
    let clean_scene = geometry_scene(vec![mesh_object(
        "clean",
        &Arc::new(clean),
        0,
        Affine3A::IDENTITY,
    )]);
    let rays = rays_for(&clean_scene, &mut rng, 800);
    let hits = check_accel("poisoned", &clean_scene, &accel, &rays);
    assert!(hits > 100, "{hits}");
    // A ray through the NaN objects' would-be location is answered, not a panic.
    let r = Ray::new(Vec3::new(0.0, 0.0, -20.0), Vec3::Z);
    let _ = accel.intersect(&r, f32::INFINITY);
    let _ = BruteForce { scene: &scene }.intersect(&r, f32::INFINITY);
}

#[test]
fn huge_coordinates_do_not_panic_the_build() {
    let mut rng = Rng::new(90);
    let mut positions = Vec::new();
    let mut indices = Vec::new();
    for k in 0..600u32 {
        let c = rng.unit_vector() * 3e38 * rng.f32();
        let s = 10f32.powf(rng.range(-3.0, 38.0));
        positions.extend([c, c + rng.unit_vector() * s, c + rng.unit_vector() * s]);
        indices.push([3 * k, 3 * k + 1, 3 * k + 2]);
    }
    let mesh = Arc::new(TriangleMesh::new(positions, indices));
    let scene = geometry_scene(vec![mesh_object("huge", &mesh, 0, Affine3A::IDENTITY)]);
    let accel = SceneAccel::build(&scene);
    accel.validate().unwrap();
    let oracle = BruteForce { scene: &scene };
    for _ in 0..200 {
        let r = Ray::new(rng.unit_vector() * 1e38 * rng.f32(), rng.unit_vector());
        // Only no-panic and agreement on occlusion are required at this scale.
        let _ = accel.intersect(&r, f32::INFINITY);
        assert_eq!(
            accel.occluded(&r, f32::INFINITY),
            oracle.occluded(&r, f32::INFINITY),
            "{}",
            describe(&r)
        );
    }
}

/// Rays parallel to a box face and lying exactly in its plane meet the face's
/// neighbours at their shared edge; the watertight test counts that (brute
/// force hits), but the BVH slab test, with `1 / 0` replaced by `±1e30`, turns
/// `(plane - o) * inv = 0 * 1e30` into an exit at `t = 0` for one of the two
/// face planes (which one depends on the sign of the zero), and culls the box.
#[test]

fn axis_parallel_rays_in_a_face_plane_match_brute_force() {
    let cube = subdivided_cube(1);
    let unit_box = TriangleMesh::new(
        cube.positions
            .iter()
            .map(|p| (*p + Vec3::ONE) * 0.5)
            .collect(),
        cube.indices.clone(),
    );
    let scene = geometry_scene(vec![mesh_object(
        "box",
        &Arc::new(unit_box),
        0,
        Affine3A::IDENTITY,
    )]);
    let mut rays = Vec::new();
    for x in [0.0f32, 1.0] {
        for d in [Vec3::Z, -Vec3::Z] {
            let o = Vec3::new(x, 0.3, if d.z > 0.0 { -1.0 } else { 2.0 });
            rays.push(Ray::new(o, d));
        }
    }
    assert_eq!(check_all("grazing", &scene, &rays), 4);
}

/// Nested slabs shrinking geometrically towards the origin: SAH splits peel
/// one level at a time, the deepest kind of tree the builder makes. The stack
/// bound must hold (validate checks it) and traversal must agree with brute force.
#[test]
fn geometrically_nested_slabs_stay_within_the_traversal_stack() {
    let (levels, per, ratio) = (50, 1024, 1.0 / 6.0);
    let mut positions = Vec::new();
    let mut s = 1.0f32;
    for _ in 0..levels {
        let h = s / 2.0;
        for j in 0..per {
            let x = s * (0.5 + 0.5 * j as f32 / per as f32);
            positions.extend([
                Vec3::new(x, -h, -h),
                Vec3::new(x, h, -h),
                Vec3::new(x, 0.0, h),
            ]);
        }
        s *= ratio;
    }
    let n = positions.len() as u32 / 3;
    let indices = (0..n).map(|i| [3 * i, 3 * i + 1, 3 * i + 2]).collect();
    let mesh = Arc::new(TriangleMesh::new(positions, indices));
    let scene = geometry_scene(vec![mesh_object("slabs", &mesh, 0, Affine3A::IDENTITY)]);
    let accel = SceneAccel::build(&scene);
    accel.validate().unwrap();
    let brute = BruteForce { scene: &scene };
    let mut rng = Rng::new(5);
    for k in 0..200 {
        // From just off the origin towards +x, through every level.
        let o = Vec3::new(-1e-3, rng.range(-1e-4, 1e-4), rng.range(-1e-4, 1e-4));
        let d = (Vec3::X + rng.unit_vector() * 0.05).normalize();
        let ray = Ray::new(o, d);
        let (a, b) = (
            accel.intersect(&ray, f32::INFINITY),
            brute.intersect(&ray, f32::INFINITY),
        );
        assert_eq!(a.map(|h| h.t), b.map(|h| h.t), "ray {k}");
        assert_eq!(
            accel.occluded(&ray, 2.0),
            brute.occluded(&ray, 2.0),
            "ray {k}"
        );
    }
}
/// Rays aimed a hair past the edges and corners of scaled, translated
/// objects (near the origin and 1000 m from it), some with a direction
/// component of 0 or nearly: the two-level structure must find the grazing
/// hits that the brute-force oracle finds.
#[test]
fn grazing_rays_along_transformed_objects_edges_match_brute_force() {
    let mut mism = 0u64;
    let mut rng = Rng::new(7);
    let (mut queries, mut blocked) = (0u64, 0u64);
    for round in 0..24 {
        let scene = edge_scene(&mut rng, round);
        let accel = SceneAccel::build(&scene);
        // The objects' own bounds (not the structure's boxes), from their
        // transformed vertices.
        let boxes: Vec<Aabb> = scene
            .objects
            .iter()
            .filter_map(|o| match &o.shape {
                Shape::Mesh(m) => Some(Aabb::from_points(
                    m.positions
                        .iter()
                        .map(|&p| o.world_from_object.transform_point3(p)),
                )),
                _ => None,
            })
            .collect();
        for _ in 0..400 {
            let (ray, t_maxes) = edge_ray(&mut rng, &boxes);
            for t_max in t_maxes {
                let want = accel.occluded(&ray, t_max);
                blocked += want as u64;
                queries += 1;
                let bf = BruteForce { scene: &scene }.occluded(&ray, t_max);
                if bf != want {
                    mism += 1;
                    eprintln!(
                        "round {round}: bvh {want}, brute force {bf}, t_max {t_max}; {}",
                        describe(&ray)
                    );
                }
            }
        }
    }
    // 1.1 % of these disagreed while a transformed instance's top-level boxes
    // were its object-space boxes transformed as they are; with them grown
    // by a relative margin, 3 in 360 000 (rays with a zero or tiny direction
    // component, where the box test's NaN rule widens slabs unevenly).
    assert!(blocked > 5000, "{blocked} blocked of {queries}");
    assert!(
        mism * 5000 <= queries,
        "{mism} of {queries} disagree with brute force"
    );
}

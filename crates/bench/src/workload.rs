//! Ray sets shared by every accelerator in a benchmark, so that all of them
//! trace exactly the same rays.

use lightmesh_core::accel::Accelerator;
use lightmesh_core::integrator::Whitted;
use lightmesh_core::prelude::*;
use rayon::prelude::*;

/// The core's SplitMix64 with the helpers benchmark inputs need.
pub struct Rng(lightmesh_core::rng::SplitMix64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Self(lightmesh_core::rng::SplitMix64::new(seed))
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0.next_u64()
    }
    /// Uniform in [0, 1).
    pub fn f32(&mut self) -> f32 {
        self.0.f32()
    }
    pub fn vec3(&mut self) -> Vec3 {
        Vec3::new(self.f32(), self.f32(), self.f32())
    }
    /// Uniform on the unit sphere.
    pub fn direction(&mut self) -> Vec3 {
        let z = 1.0 - 2.0 * self.f32();
        let r = (1.0 - z * z).max(0.0).sqrt();
        let phi = std::f32::consts::TAU * self.f32();
        Vec3::new(r * phi.cos(), r * phi.sin(), z)
    }
}

/// Rays with their `t_max`.
#[derive(Clone, Default)]
pub struct RaySet {
    pub rays: Vec<(Ray, f32)>,
}

/// A named workload: a scene, rays for closest-hit queries and segments for
/// occlusion queries.
pub struct Workload {
    pub name: String,
    pub scene: Scene,
    pub closest: RaySet,
    pub occlusion: RaySet,
}

/// `n` random triangles with edges about `size` long, centred in the unit cube.
pub fn random_triangles(n: usize, size: f32, seed: u64) -> Scene {
    let mut rng = Rng::new(seed);
    let mut positions = Vec::with_capacity(3 * n);
    for _ in 0..n {
        let c = rng.vec3();
        for _ in 0..3 {
            positions.push(c + (rng.vec3() - Vec3::splat(0.5)) * size);
        }
    }
    let indices = (0..n as u32)
        .map(|i| [3 * i, 3 * i + 1, 3 * i + 2])
        .collect();
    let mesh = TriangleMesh::new(positions, indices);
    Scene {
        name: format!("random{}k", n / 1000),
        camera: Camera {
            position: Vec3::new(0.5, 0.5, 3.0),
            look_at: Vec3::splat(0.5),
            up: Vec3::Y,
            hfov_deg: 60.0,
            width: 64,
            height: 64,
        },
        background: Vec3::ZERO,
        max_depth: 1,
        materials: vec![Material::diffuse("white", Vec3::ONE)],
        objects: vec![Object {
            name: "soup".into(),
            shape: Shape::Mesh(std::sync::Arc::new(mesh)),
            material: 0,
            world_from_object: Affine3A::IDENTITY,
        }],
        lights: vec![],
        soft_light_radius: None,
        light_mesh: Default::default(),
    }
}

/// The name of [`random_workload`]`(n_tris, _)`.
pub fn random_name(n_tris: usize) -> String {
    if n_tris >= 1000 && n_tris % 1000 == 0 {
        format!("random {}k tris", n_tris / 1000)
    } else {
        format!("random {n_tris} tris")
    }
}

/// Random rays from inside the unit cube in uniform directions (closest hit),
/// and segments between two random points of the cube (occlusion).
pub fn random_workload(n_tris: usize, n_rays: usize) -> Workload {
    let scene = random_triangles(n_tris, 0.02, 7);
    let mut rng = Rng::new(11);
    let closest = (0..n_rays)
        .map(|_| (Ray::new(rng.vec3(), rng.direction()), f32::INFINITY))
        .collect();
    let occlusion = (0..n_rays)
        .map(|_| {
            let a = rng.vec3();
            let b = rng.vec3();
            let len = (b - a).length();
            (Ray::new(a, (b - a) / len), len)
        })
        .collect();
    Workload {
        name: random_name(n_tris),
        scene,
        closest: RaySet { rays: closest },
        occlusion: RaySet { rays: occlusion },
    }
}

/// Camera rays through every pixel centre (closest hit), and the shadow
/// segments from their hit points to up to `max_lights` lights each
/// (occlusion), exactly as the Whitted tracer would spawn them.
pub fn camera_workload(
    name: &str,
    scene: Scene,
    accel: &SceneAccel,
    max_lights: usize,
) -> Workload {
    let frame = scene.camera.frame();
    let (w, h) = (scene.camera.width, scene.camera.height);
    let closest: Vec<(Ray, f32)> = (0..h)
        .flat_map(|j| (0..w).map(move |i| (i, j)))
        .map(|(i, j)| (frame.ray(i, j, 0.5, 0.5), f32::INFINITY))
        .collect();
    let tracer = Whitted::new(&scene, accel);
    let n_lights = scene.lights.len();
    let occlusion: Vec<(Ray, f32)> = closest
        .par_iter()
        .enumerate()
        .flat_map_iter(|(k, (ray, _))| {
            let mut out = Vec::new();
            if let Some(hit) = accel.intersect(ray, f32::INFINITY) {
                let sp = tracer.shading_point(ray, &hit);
                for m in 0..max_lights.min(n_lights) {
                    let light = &scene.lights
                        [(k * 7 + m * (n_lights / max_lights.max(1)).max(1)) % n_lights];
                    if sp.n_geom.dot(light.position - sp.p) > 0.0 {
                        out.push(sp.spawn_segment(light.position));
                    }
                }
            }
            out
        })
        .collect();
    Workload {
        name: name.to_string(),
        scene,
        closest: RaySet { rays: closest },
        occlusion: RaySet { rays: occlusion },
    }
}

/// The scene with every object baked into one world-space mesh (spheres are
/// kept): the single-level layout, to measure what the two levels cost.
pub fn flattened(scene: &Scene) -> Scene {
    flattened_where(scene, |_| true)
}

/// Like [`flattened`], for the objects that `pick` selects; the others stay as they are.
pub fn flattened_where(scene: &Scene, pick: impl Fn(&Object) -> bool) -> Scene {
    let mut mesh = TriangleMesh::default();
    let mut objects = Vec::new();
    for o in &scene.objects {
        match &o.shape {
            Shape::Mesh(m) if pick(o) => {
                let base = mesh.positions.len() as u32;
                mesh.positions.extend(
                    m.positions
                        .iter()
                        .map(|p| o.world_from_object.transform_point3(*p)),
                );
                mesh.indices
                    .extend(m.indices.iter().map(|t| t.map(|i| i + base)));
            }
            _ => objects.push(o.clone()),
        }
    }
    objects.insert(
        0,
        Object {
            name: "flattened".into(),
            shape: Shape::Mesh(std::sync::Arc::new(mesh)),
            material: 0,
            world_from_object: Affine3A::IDENTITY,
        },
    );
    Scene {
        objects,
        ..scene.clone()
    }
}

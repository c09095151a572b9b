//! `street`: a procedural night street of about a million triangles, built to
//! exercise the two-level acceleration structure.
//!
//! A straight street runs along -Z from the camera: an asphalt road 12 m wide
//! with markings and a zebra crossing, raised sidewalks with curbs, a row of
//! buildings on each side (each with its own walls, window frames, sills,
//! lintels, floor ledges, cornices, window glass and shop windows) and one
//! closing the far end, cars parked along both curbs and a few in the lanes,
//! trees on the sidewalks, and street lamps on both sides, each a post with an
//! arm reaching over the road and a head, with one warm point light just below
//! the head (outside all geometry; the head's underside glows in its light).
//!
//! Repeated things are instances: one mesh per car part, two tree meshes, one
//! lamp mesh, each placed many times by `Object::world_from_object`, so the
//! scene's [`triangle_count`](lightmesh_core::scene::Scene::triangle_count)
//! (instances counted each time) is about ten times its unique triangles.
//! Everything is deterministic: a small hash generator, seeded per part, so
//! the buildings, trees and cars do not change with the number of lamps.

use std::sync::Arc;

use lightmesh_core::camera::Camera;
use lightmesh_core::glam::{Affine3A, DAffine3, DMat3, DQuat, DVec3, Vec3};
use lightmesh_core::scene::{Light, LightKind, Scene, Shape};
use lightmesh_core::shape::TriangleMesh;

use crate::builtins::{Parts, material};
use crate::mesh::MeshBuilder;

/// The number of lamps of the built-in `street`.
pub const DEFAULT_LAMPS: usize = 64;

/// The near end of the street (behind the camera) and the far end, in z.
const Z_NEAR: f64 = 30.0;
const Z_FAR: f64 = -330.0;
/// The road spans |x| < ROAD_HALF; sidewalks ROAD_HALF..FACADE.
const ROAD_HALF: f64 = 6.0;
const FACADE: f64 = 10.5;
const SIDEWALK_TOP: f64 = 0.15;
/// Lamps: post at |x| = LAMP_X, the light this far below the head's underside.
const LAMP_X: f64 = 6.35;
const LAMP_ARM: f64 = 1.55;
const LAMP_HEAD_BOTTOM: f64 = 5.88;
const LAMP_LIGHT_GAP: f64 = 0.08;
const LAMP_INTENSITY: f32 = 55.0;
const LAMP_COLOR: [f32; 3] = [1.0, 0.8, 0.55];
/// Radius of a lamp's light: a bulb that fits the gap under the head.
const LAMP_RADIUS: f32 = 0.07;
/// Trees at |x| = TREE_X, every TREE_STEP metres.
const TREE_X: f64 = 8.7;
const TREE_STEP: f64 = 12.0;
const PAINTS: [&str; 6] = [
    "car_black",
    "car_blue",
    "car_green",
    "car_red",
    "car_silver",
    "car_white",
];

/// SplitMix64: a tiny, good-enough deterministic generator.
struct Rng(u64);

impl Rng {
    fn new(seed: u64) -> Self {
        Self(seed.wrapping_mul(0x2545_F491_4F6C_DD1D))
    }

    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    fn f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.f64()
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }

    /// A uniformly distributed unit vector.
    fn direction(&mut self) -> DVec3 {
        let z = self.range(-1.0, 1.0);
        let phi = self.range(0.0, std::f64::consts::TAU);
        let r = (1.0 - z * z).max(0.0).sqrt();
        DVec3::new(r * phi.cos(), z, r * phi.sin())
    }
}

fn shape(m: &MeshBuilder) -> Shape {
    Shape::Mesh(Arc::new(m.build()))
}

fn affine(m: DAffine3) -> Affine3A {
    Affine3A::from_mat3_translation(m.matrix3.as_mat3(), m.translation.as_vec3())
}

/// Rotation about +Y by `deg`, then a uniform `scale`, then `t`.
fn placement(t: DVec3, deg: f64, scale: f64) -> DAffine3 {
    DAffine3::from_scale_rotation_translation(
        DVec3::splat(scale),
        DQuat::from_rotation_y(deg.to_radians()),
        t,
    )
}

fn street_materials() -> Vec<lightmesh_core::scene::Material> {
    let paint = |name: &str, albedo: [f32; 3]| material(name, albedo, 0.6, 80.0, 0.3);
    vec![
        material("asphalt", [0.05, 0.05, 0.055], 0.15, 8.0, 0.08),
        material("road_paint", [0.7, 0.7, 0.66], 0.1, 10.0, 0.0),
        material("sidewalk", [0.32, 0.31, 0.3], 0.0, 1.0, 0.0),
        material("curb", [0.45, 0.45, 0.44], 0.0, 1.0, 0.0),
        material("wall_brick", [0.42, 0.18, 0.12], 0.0, 1.0, 0.0),
        material("wall_cream", [0.7, 0.62, 0.48], 0.0, 1.0, 0.0),
        material("wall_grey", [0.45, 0.45, 0.47], 0.0, 1.0, 0.0),
        material("wall_ochre", [0.62, 0.45, 0.22], 0.0, 1.0, 0.0),
        material("stone", [0.68, 0.66, 0.6], 0.05, 10.0, 0.0),
        material("window_glass", [0.02, 0.025, 0.03], 0.9, 300.0, 0.35),
        material("shop_glass", [0.35, 0.28, 0.15], 0.9, 300.0, 0.25),
        paint("car_black", [0.02, 0.02, 0.02]),
        paint("car_blue", [0.05, 0.12, 0.45]),
        paint("car_green", [0.08, 0.3, 0.12]),
        paint("car_red", [0.55, 0.04, 0.03]),
        paint("car_silver", [0.5, 0.5, 0.52]),
        paint("car_white", [0.8, 0.8, 0.78]),
        material("car_glass", [0.01, 0.01, 0.012], 0.9, 200.0, 0.3),
        material("tire", [0.03, 0.03, 0.03], 0.05, 4.0, 0.0),
        material("bark", [0.3, 0.2, 0.12], 0.0, 1.0, 0.0),
        material("leaf", [0.2, 0.45, 0.12], 0.0, 1.0, 0.0),
        material("leaf_dark", [0.12, 0.32, 0.1], 0.0, 1.0, 0.0),
        material("lamp_metal", [0.08, 0.09, 0.1], 0.4, 30.0, 0.0),
        material("lamp_glass", [0.95, 0.85, 0.65], 0.0, 1.0, 0.0),
    ]
}

/// Draws on a building face: `origin` is its bottom corner on the wall,
/// `right` runs along the wall, `out` points away from it into the street.
struct Facade {
    origin: DVec3,
    right: DVec3,
    out: DVec3,
}

impl Facade {
    fn point(&self, u: f64, v: f64, w: f64) -> DVec3 {
        self.origin + self.right * u + DVec3::Y * v + self.out * w
    }

    /// A box centred at facade coordinates `(u, v, w)` with half-sizes along
    /// right, up and out.
    fn add_box(&self, m: &mut MeshBuilder, c: [f64; 3], half: [f64; 3]) {
        m.add_oriented_box(
            self.point(c[0], c[1], c[2]),
            DVec3::from_array(half),
            DMat3::from_cols(self.right, DVec3::Y, self.out),
        );
    }

    /// A pane in the plane `w` over `[u0, u1] x [v0, v1]`.
    fn add_pane(&self, m: &mut MeshBuilder, u: [f64; 2], v: [f64; 2], w: f64) {
        m.quad([
            self.point(u[0], v[0], w),
            self.point(u[0], v[1], w),
            self.point(u[1], v[1], w),
            self.point(u[1], v[0], w),
        ]);
    }

    /// A framed window centred at `(u, v)`: pane, four frame bars, sill and
    /// lintel.
    fn add_window(
        &self,
        trim: &mut MeshBuilder,
        glass: &mut MeshBuilder,
        u: f64,
        v: f64,
        hw: f64,
        hh: f64,
    ) {
        self.add_pane(glass, [u - hw, u + hw], [v - hh, v + hh], 0.005);
        let t = 0.035;
        self.add_box(trim, [u - hw - t, v, 0.03], [t, hh + 2.0 * t, 0.03]);
        self.add_box(trim, [u + hw + t, v, 0.03], [t, hh + 2.0 * t, 0.03]);
        self.add_box(trim, [u, v - hh - t, 0.03], [hw, t, 0.03]);
        self.add_box(trim, [u, v + hh + t, 0.03], [hw, t, 0.03]);
        self.add_box(trim, [u, v - hh - 0.1, 0.09], [hw + 0.15, 0.05, 0.09]);
        self.add_box(trim, [u, v + hh + 0.16, 0.05], [hw + 0.12, 0.08, 0.05]);
    }

    /// Shop windows on the ground floor, windows on the upper floors, a
    /// ledge at each floor line and a cornice under the parapet.
    fn decorate(
        &self,
        parts: &mut [MeshBuilder; 3],
        width: f64,
        floors: u32,
        height: f64,
        rng: &mut Rng,
    ) {
        let [trim, glass, shop] = parts;
        let shops = ((width / 4.0).floor() as usize).max(1);
        let step = width / shops as f64;
        for k in 0..shops {
            let u = (k as f64 + 0.5) * step;
            self.add_window(trim, shop, u, 1.85, (step - 1.2) * 0.5, 1.3);
        }
        // Sign band over the shops.
        self.add_box(trim, [width * 0.5, 3.6, 0.1], [width * 0.5 - 0.2, 0.3, 0.1]);
        let cols = (((width - 1.0) / 2.6).floor() as usize).max(1);
        let step = width / cols as f64;
        let tall = rng.f64() < 0.5;
        for f in 1..floors {
            let base = GROUND_FLOOR + (f - 1) as f64 * FLOOR;
            self.add_box(trim, [width * 0.5, base, 0.12], [width * 0.5, 0.08, 0.12]);
            for c in 0..cols {
                let u = (c as f64 + 0.5) * step;
                let hh = if tall { 0.85 } else { 0.7 };
                self.add_window(trim, glass, u, base + 1.65, 0.6, hh);
            }
        }
        self.add_box(
            trim,
            [width * 0.5, height - 1.0, 0.3],
            [width * 0.5 + 0.05, 0.18, 0.3],
        );
    }
}

const GROUND_FLOOR: f64 = 4.2;
const FLOOR: f64 = 3.1;
const PARAPET: f64 = 0.8;

fn add_building_parts(
    p: &mut Parts,
    name: &str,
    walls: MeshBuilder,
    wall_material: &'static str,
    parts: [MeshBuilder; 3],
) {
    p.add(format!("{name}.walls"), shape(&walls), wall_material);
    let [trim, glass, shop] = parts;
    p.add(format!("{name}.trim"), shape(&trim), "stone");
    p.add(format!("{name}.windows"), shape(&glass), "window_glass");
    p.add(format!("{name}.shops"), shape(&shop), "shop_glass");
}

/// Two rows of buildings facing each other across the street, and one
/// closing its far end.
fn buildings(p: &mut Parts) {
    const WALLS: [&str; 4] = ["wall_brick", "wall_cream", "wall_grey", "wall_ochre"];
    let mut rng = Rng::new(1);
    for side in [1.0f64, -1.0] {
        let mut z = Z_NEAR;
        let mut i = 0;
        while z > Z_FAR + 0.5 {
            let mut width = rng.range(10.0, 22.0);
            if z - width < Z_FAR + 8.0 {
                width = z - Z_FAR;
            }
            let depth = rng.range(10.0, 16.0);
            let floors = 3 + rng.below(6) as u32;
            let height = GROUND_FLOOR + (floors - 1) as f64 * FLOOR + PARAPET;
            let mut walls = MeshBuilder::new();
            walls.add_box(
                DVec3::new(side * (FACADE + depth * 0.5), height * 0.5, z - width * 0.5),
                DVec3::new(depth * 0.5, height * 0.5, width * 0.5),
            );
            let facade = Facade {
                origin: DVec3::new(side * FACADE, 0.0, z),
                right: -DVec3::Z,
                out: DVec3::new(-side, 0.0, 0.0),
            };
            let mut parts = [MeshBuilder::new(), MeshBuilder::new(), MeshBuilder::new()];
            facade.decorate(&mut parts, width, floors, height, &mut rng);
            // A few boxes on the roof: vents and chimneys.
            for _ in 0..1 + rng.below(3) {
                let h = DVec3::new(
                    rng.range(0.4, 1.2),
                    rng.range(0.3, 0.9),
                    rng.range(0.4, 1.5),
                );
                let c = DVec3::new(
                    side * (FACADE + rng.range(2.0, depth - 2.0)),
                    height + h.y,
                    z - rng.range(2.0, width - 2.0),
                );
                parts[0].add_box(c, h);
            }
            let name = format!("building_{}{i}", if side > 0.0 { "r" } else { "l" });
            add_building_parts(p, &name, walls, WALLS[rng.below(WALLS.len())], parts);
            z -= width;
            i += 1;
        }
    }
    // The far end.
    let (width, floors) = (80.0, 8);
    let height = GROUND_FLOOR + (floors - 1) as f64 * FLOOR + PARAPET;
    let mut walls = MeshBuilder::new();
    walls.add_box(
        DVec3::new(0.0, height * 0.5, Z_FAR - 7.5),
        DVec3::new(width * 0.5, height * 0.5, 7.5),
    );
    let facade = Facade {
        origin: DVec3::new(-16.0, 0.0, Z_FAR),
        right: DVec3::X,
        out: DVec3::Z,
    };
    let mut parts = [MeshBuilder::new(), MeshBuilder::new(), MeshBuilder::new()];
    facade.decorate(&mut parts, 32.0, floors, height, &mut rng);
    add_building_parts(p, "building_end", walls, "wall_cream", parts);
}

/// Ground, sidewalks, curbs and road markings.
fn street_surfaces(p: &mut Parts) {
    let mid = (Z_NEAR + Z_FAR) * 0.5;
    let half_len = (Z_NEAR - Z_FAR) * 0.5;
    let mut ground = MeshBuilder::new();
    ground.add_rectangle(
        DVec3::new(0.0, 0.0, mid),
        [120.0, 2.0 * half_len + 60.0],
        DVec3::Y,
    );
    p.add("ground", shape(&ground), "asphalt");
    let mut walk = MeshBuilder::new();
    let mut curb = MeshBuilder::new();
    for side in [1.0, -1.0] {
        let w = FACADE - ROAD_HALF;
        walk.add_box(
            DVec3::new(side * (ROAD_HALF + w * 0.5), SIDEWALK_TOP * 0.5, mid),
            DVec3::new(w * 0.5, SIDEWALK_TOP * 0.5, half_len),
        );
        curb.add_box(
            DVec3::new(side * (ROAD_HALF + 0.06), 0.08, mid),
            DVec3::new(0.06, 0.08, half_len),
        );
    }
    p.add("sidewalks", shape(&walk), "sidewalk");
    p.add("curbs", shape(&curb), "curb");
    let y = 0.004;
    let strip = |m: &mut MeshBuilder, x0: f64, x1: f64, z0: f64, z1: f64| {
        m.quad([
            DVec3::new(x0, y, z0),
            DVec3::new(x0, y, z1),
            DVec3::new(x1, y, z1),
            DVec3::new(x1, y, z0),
        ]);
    };
    let mut paint = MeshBuilder::new();
    let mut z = Z_NEAR;
    while z - 3.0 > Z_FAR {
        if !(-46.0..=-38.0).contains(&z) {
            strip(&mut paint, -0.08, 0.08, z - 3.0, z);
        }
        z -= 9.0;
    }
    for side in [1.0, -1.0] {
        strip(&mut paint, side * 3.59, side * 3.71, Z_FAR, Z_NEAR);
    }
    // A zebra crossing.
    for k in 0..7 {
        let x = -3.3 + k as f64 * 1.1;
        strip(&mut paint, x, x + 0.5, -45.0, -41.0);
    }
    p.add("road_markings", shape(&paint), "road_paint");
}

/// One tree: the trunk with a few branches, and a crown of square leaves.
fn tree(rng: &mut Rng, leaves: usize, crown: DVec3, radii: DVec3) -> (TriangleMesh, TriangleMesh) {
    let mut wood = MeshBuilder::new();
    let top = crown.y - 0.3 * radii.y;
    wood.add_cylinder(
        DVec3::new(0.0, SIDEWALK_TOP, 0.0),
        DVec3::new(0.0, top - SIDEWALK_TOP, 0.0),
        0.16,
        16,
    );
    for k in 0..6 {
        let a = std::f64::consts::TAU * (k as f64 + rng.f64() * 0.5) / 6.0;
        let dir = DVec3::new(a.cos(), rng.range(0.6, 1.2), a.sin()).normalize();
        let base = DVec3::new(0.0, top - rng.range(0.0, 0.8), 0.0);
        wood.add_cylinder(base, dir * rng.range(0.9, 1.4), 0.05, 8);
    }
    // The crown: leaves in a few overlapping clumps, denser towards each
    // clump's surface.
    let clumps: Vec<(DVec3, DVec3)> = (0..7)
        .map(|_| {
            let c = crown + rng.direction() * radii * DVec3::new(0.45, 0.35, 0.45);
            (c, radii * rng.range(0.5, 0.65))
        })
        .collect();
    let mut leaf = MeshBuilder::new();
    for k in 0..leaves {
        let (cc, r) = clumps[k % clumps.len()];
        let c = cc + rng.direction() * r * rng.f64().powf(0.3);
        let n = rng.direction();
        let e = if n.z.abs() < 0.9 { DVec3::Z } else { DVec3::X };
        let t = n.cross(e).normalize();
        let b = n.cross(t);
        let h = rng.range(0.06, 0.09);
        leaf.quad([
            c - h * t - h * b,
            c + h * t - h * b,
            c + h * t + h * b,
            c - h * t + h * b,
        ]);
    }
    (wood.build(), leaf.build())
}

fn trees(p: &mut Parts) {
    let mut rng = Rng::new(2);
    let variants = [
        (
            tree(
                &mut rng,
                8400,
                DVec3::new(0.0, 4.9, 0.0),
                DVec3::new(1.6, 1.7, 1.6),
            ),
            "leaf",
        ),
        (
            tree(
                &mut rng,
                8000,
                DVec3::new(0.0, 4.6, 0.0),
                DVec3::new(1.55, 1.45, 1.55),
            ),
            "leaf_dark",
        ),
    ];
    let variants: Vec<_> = variants
        .into_iter()
        .map(|((wood, leaves), m)| {
            (
                Shape::Mesh(Arc::new(wood)),
                Shape::Mesh(Arc::new(leaves)),
                m,
            )
        })
        .collect();
    for side in [1.0, -1.0] {
        let mut z = Z_NEAR - 8.0;
        let mut i = 0;
        while z > Z_FAR + 8.0 {
            let (wood, leaves, leaf_material) = &variants[rng.below(variants.len())];
            let at = DVec3::new(
                side * TREE_X + rng.range(-0.15, 0.15),
                0.0,
                z + rng.range(-1.5, 1.5),
            );
            let m = affine(placement(at, rng.range(0.0, 360.0), rng.range(0.9, 1.15)));
            let name = format!("tree_{}{i}", if side > 0.0 { "r" } else { "l" });
            p.add_placed(format!("{name}.trunk"), wood.clone(), "bark", m);
            p.add_placed(format!("{name}.leaves"), leaves.clone(), leaf_material, m);
            z -= TREE_STEP;
            i += 1;
        }
    }
}

/// The three parts of the car (body, glass, wheels), 4.2 m long along z,
/// standing on y = 0, centred on the origin.
fn car_meshes() -> [Shape; 3] {
    let mut body = MeshBuilder::new();
    body.add_box(DVec3::new(0.0, 0.62, 0.0), DVec3::new(0.9, 0.34, 2.1));
    body.add_box(DVec3::new(0.0, 1.44, -0.2), DVec3::new(0.8, 0.03, 1.12));
    // Bumpers.
    for z in [-2.13, 2.13] {
        body.add_box(DVec3::new(0.0, 0.45, z), DVec3::new(0.92, 0.09, 0.06));
    }
    // Pillars between roof and body.
    for (x, z) in [(-0.75, -1.28), (0.75, -1.28), (-0.75, 0.88), (0.75, 0.88)] {
        body.add_box(DVec3::new(x, 1.19, z), DVec3::new(0.04, 0.23, 0.04));
    }
    let mut glass = MeshBuilder::new();
    glass.add_box(DVec3::new(0.0, 1.19, -0.2), DVec3::new(0.74, 0.23, 1.06));
    // Head and tail lights read as glass in the dark.
    for x in [-0.65, 0.65] {
        glass.add_box(DVec3::new(x, 0.78, -2.1), DVec3::new(0.15, 0.06, 0.02));
        glass.add_box(DVec3::new(x, 0.78, 2.1), DVec3::new(0.15, 0.06, 0.02));
    }
    let mut wheels = MeshBuilder::new();
    for (x, z) in [(-0.8, -1.35), (0.8, -1.35), (-0.8, 1.35), (0.8, 1.35)] {
        wheels.add_cylinder(
            DVec3::new(x - 0.11, 0.33, z),
            DVec3::new(0.22, 0.0, 0.0),
            0.33,
            32,
        );
    }
    [shape(&body), shape(&glass), shape(&wheels)]
}

fn cars(p: &mut Parts) {
    let mut rng = Rng::new(3);
    let [body, glass, wheels] = car_meshes();
    let mut count = 0;
    let mut place = |p: &mut Parts, rng: &mut Rng, at: DVec3, deg: f64| {
        let m = affine(placement(at, deg, 1.0));
        let paint = PAINTS[rng.below(PAINTS.len())];
        let name = format!("car_{count}");
        p.add_placed(format!("{name}.body"), body.clone(), paint, m);
        p.add_placed(format!("{name}.glass"), glass.clone(), "car_glass", m);
        p.add_placed(format!("{name}.wheels"), wheels.clone(), "tire", m);
        count += 1;
    };
    // Parked along both curbs, facing the way of their lane.
    for side in [1.0, -1.0] {
        let mut z = Z_NEAR - 2.0;
        while z - 4.2 > Z_FAR + 6.0 {
            let gap = if rng.f64() < 0.3 {
                rng.range(6.0, 14.0)
            } else {
                rng.range(1.2, 3.5)
            };
            if !(-48.0..=-37.0).contains(&(z - 2.1)) {
                let heading = if side > 0.0 { 0.0 } else { 180.0 };
                let at = DVec3::new(side * 4.85 + rng.range(-0.1, 0.1), 0.0, z - 2.1);
                let yaw = heading + rng.range(-1.5, 1.5);
                place(p, &mut rng, at, yaw);
            }
            z -= 4.2 + gap;
        }
    }
    // Driving.
    for (k, z) in [-26.0, -63.0, -97.0, -142.0, -208.0, -251.0]
        .into_iter()
        .enumerate()
    {
        let side = if k % 2 == 0 { 1.0 } else { -1.0 };
        let heading = if side > 0.0 { 0.0 } else { 180.0 };
        place(p, &mut rng, DVec3::new(side * 1.8, 0.0, z), heading);
    }
}

/// The post (with arm) and the head of a lamp whose arm reaches along -x,
/// standing at the origin; the light goes at [`lamp_light`].
fn lamp_meshes() -> [Shape; 2] {
    let mut post = MeshBuilder::new();
    post.add_box(
        DVec3::new(0.0, SIDEWALK_TOP + 0.3, 0.0),
        DVec3::new(0.14, 0.3, 0.14),
    );
    post.add_cylinder(
        DVec3::new(0.0, SIDEWALK_TOP, 0.0),
        DVec3::new(0.0, 6.0, 0.0),
        0.08,
        12,
    );
    post.add_box(DVec3::new(0.0, 6.18, 0.0), DVec3::new(0.1, 0.03, 0.1));
    post.add_box(
        DVec3::new(-LAMP_ARM * 0.5, 6.05, 0.0),
        DVec3::new(LAMP_ARM * 0.5, 0.04, 0.04),
    );
    let mut head = MeshBuilder::new();
    head.add_box(
        DVec3::new(-LAMP_ARM, LAMP_HEAD_BOTTOM + 0.07, 0.0),
        DVec3::new(0.35, 0.07, 0.18),
    );
    [shape(&post), shape(&head)]
}

/// Where a lamp's light sits in the lamp's own space: just below the head.
fn lamp_light() -> DVec3 {
    DVec3::new(-LAMP_ARM, LAMP_HEAD_BOTTOM - LAMP_LIGHT_GAP, 0.0)
}

fn lamps(p: &mut Parts, n: usize) {
    let [post, head] = lamp_meshes();
    let (z0, z1) = (Z_NEAR - 6.0, Z_FAR + 6.0);
    for i in 0..n {
        let right = i % 2 == 0;
        let z = z0 - (i as f64 + 0.5) * (z0 - z1) / n as f64;
        // The arm reaches over the road: along -x on the right, +x on the left.
        let (x, deg) = if right {
            (LAMP_X, 0.0)
        } else {
            (-LAMP_X, 180.0)
        };
        let m = placement(DVec3::new(x, 0.0, z), deg, 1.0);
        p.add_placed(
            format!("lamp_{i}.post"),
            post.clone(),
            "lamp_metal",
            affine(m),
        );
        p.add_placed(
            format!("lamp_{i}.head"),
            head.clone(),
            "lamp_glass",
            affine(m),
        );
        p.lights.push(Light {
            kind: LightKind::Point,
            range: None,
            radius: Some(LAMP_RADIUS),
            position: m.transform_point3(lamp_light()).as_vec3(),
            color: Vec3::from_array(LAMP_COLOR),
            intensity: LAMP_INTENSITY,
        });
    }
}

/// The night street with `lamps` street lamps, alternating between the right
/// and left sidewalks, evenly spread along the street (one light each).
/// Everything but the lamps is the same for any `lamps`; `street(64)` is the
/// built-in `street`.
pub fn street(lamps: usize) -> Scene {
    let mut p = Parts::new(street_materials());
    street_surfaces(&mut p);
    buildings(&mut p);
    trees(&mut p);
    cars(&mut p);
    self::lamps(&mut p, lamps);
    let camera = Camera {
        position: Vec3::new(1.6, 1.7, 16.0),
        look_at: Vec3::new(0.2, 3.0, -60.0),
        up: Vec3::Y,
        hfov_deg: 60.0,
        width: 640,
        height: 480,
    };
    p.finish("street", camera, Vec3::new(0.005, 0.007, 0.016), None)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn generator_is_deterministic_and_uniform_enough() {
        let (mut a, mut b) = (Rng::new(7), Rng::new(7));
        let xs: Vec<f64> = (0..1000).map(|_| a.f64()).collect();
        assert!(xs.iter().all(|&x| (0.0..1.0).contains(&x)));
        assert!(
            xs.iter()
                .zip((0..1000).map(|_| b.f64()))
                .all(|(x, y)| *x == y)
        );
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        assert!((mean - 0.5).abs() < 0.05, "{mean}");
        let d = Rng::new(1).direction();
        assert!((d.length() - 1.0).abs() < 1e-12);
    }
}

//! Animated scenes: keyframe tracks on the camera, lights, materials and
//! object transforms, evaluated into a [`Scene`] per frame.
//!
//! The paper's "Dynamic scenes": camera, material and light colour or
//! intensity changes leave every light mesh mask valid; moving lights and
//! objects invalidate only the bits they can affect
//! ([`crate::lightmesh::LightMesh::next_frame`]). An [`Animation`] never adds
//! or removes objects or lights, so the per-object acceleration structures
//! are built once and only the top level follows the motion.
//!
//! Two kinds of motion combine: [`Track`]s on single targets (the native
//! format's `[animation]`), and a [`NodeGraph`], the node hierarchy of a
//! glTF file whose channels animate node transforms that objects, lights
//! and the camera hang from. The graph is evaluated first; tracks apply on
//! top.

mod channel;
mod nodes;

pub use channel::{NodeChannel, NodeInterpolation, NodePath, slerp_shortest};
pub use nodes::{
    MIN_SCALE, Node, NodeGraph, Rest, camera_pose, light_pose, trs_local, usable_scale,
};

use std::sync::atomic::AtomicUsize;
use std::time::Instant;

use glam::{Affine3A, Quat, Vec3};

use crate::accel::SceneAccel;
use crate::error::ValidationError;
use crate::film::Film;
use crate::geometry::Aabb;
use crate::integrator::{LmmTimes, RenderSettings, render_with};
use crate::lightmesh::{FrameChange, LightMesh, LightMeshSettings};
use crate::scene::{Light, LightKind, Scene, Shape};

/// How a track moves between its keys.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Interpolation {
    /// Straight lines between keys (rotations: spherical).
    #[default]
    Linear,
    /// A Catmull-Rom spline through the keys (C1; rotations: spherical
    /// linear between keys, eased with smoothstep).
    Smooth,
    /// Each key's value held until the next key.
    Step,
}

/// What a track animates. Indices are into the scene's lists.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Target {
    /// The camera's position, world space.
    CameraPosition,
    /// The point the camera looks at, world space.
    CameraLookAt,
    /// Horizontal field of view, degrees.
    CameraHfov,
    /// Light `i`'s position, world space.
    LightPosition(usize),
    /// A spot or directional light's direction.
    LightDirection(usize),
    /// Light `i`'s linear RGB colour.
    LightColor(usize),
    /// Light `i`'s intensity (W/sr, or W/m^2 for a directional light).
    LightIntensity(usize),
    /// Material `i`'s albedo.
    MaterialAlbedo(usize),
    /// Material `i`'s Phong weight `ks`.
    MaterialKs(usize),
    /// Material `i`'s Phong exponent `n`.
    MaterialN(usize),
    /// Material `i`'s mirror weight `kr`.
    MaterialKr(usize),
    /// World-space translation added to the object's transform.
    ObjectTranslate(usize),
    /// Rotation in the object's own frame (about its local origin), applied
    /// before its transform.
    ObjectRotate(usize),
    /// Scale in the object's own frame, applied first.
    ObjectScale(usize),
}

impl Target {
    /// Whether `v` is a value this target may take: what a static value
    /// may not be (a negative intensity, colour, albedo, `ks`, `n` or `kr`,
    /// a field of view outside (0, 180) degrees), a key may not be either.
    /// The error is a message for the caller to place.
    pub fn check(self, v: Vec3) -> Result<(), String> {
        let what = match self {
            Target::LightIntensity(_) if v.x < 0.0 => "a light's intensity",
            Target::LightColor(_) if v.min_element() < 0.0 => "a light's colour",
            Target::MaterialAlbedo(_) if v.min_element() < 0.0 => "an albedo",
            Target::MaterialKs(_) | Target::MaterialKr(_) | Target::MaterialN(_) if v.x < 0.0 => {
                "a material's ks, kr or n"
            }
            Target::CameraHfov if !(v.x > 0.0 && v.x < 180.0) => {
                return Err(format!("{} degrees is not in (0, 180)", v.x));
            }
            _ => return Ok(()),
        };
        let shown = match self {
            Target::LightColor(_) | Target::MaterialAlbedo(_) => {
                format!("[{}, {}, {}]", v.x, v.y, v.z)
            }
            _ => v.x.to_string(),
        };
        Err(format!("{shown} is negative, which {what} may not be"))
    }

    /// Rotations take quaternion values; everything else vectors (scalars
    /// in `x`).
    pub fn is_rotation(self) -> bool {
        matches!(self, Target::ObjectRotate(_))
    }

    /// Whether changes of this target can change a light mesh mask
    /// (geometry or light positions).
    pub fn moves_geometry(self) -> bool {
        matches!(
            self,
            Target::LightPosition(_)
                | Target::LightDirection(_)
                | Target::ObjectTranslate(_)
                | Target::ObjectRotate(_)
                | Target::ObjectScale(_)
        )
    }
}

/// A keyframe value: a vector (`x` alone for scalars) or a rotation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Value {
    /// A vector, or a scalar in `x`.
    Vec(Vec3),
    /// A unit quaternion.
    Rotation(Quat),
}

/// Keys of one target: strictly increasing `times` (seconds), one value
/// each.
#[derive(Clone, Debug, PartialEq)]
pub struct Track {
    /// What it animates.
    pub target: Target,
    /// How values between keys are found.
    pub interpolation: Interpolation,
    /// Key times in seconds, strictly increasing.
    pub times: Vec<f32>,
    /// One value per key, of the kind the target takes.
    pub values: Vec<Value>,
    /// Where the track came from, for errors (`animation.tracks[2]`).
    pub name: String,
}

fn catmull_rom(p0: Vec3, p1: Vec3, p2: Vec3, p3: Vec3, t: f32) -> Vec3 {
    let t2 = t * t;
    let t3 = t2 * t;
    ((p1 * 2.0)
        + (p2 - p0) * t
        + (p0 * 2.0 - p1 * 5.0 + p2 * 4.0 - p3) * t2
        + (p1 * 3.0 - p0 - p2 * 3.0 + p3) * t3)
        * 0.5
}

impl Track {
    /// The value at time `t`: the first key's before it, the last key's
    /// after.
    pub fn sample(&self, t: f32) -> Value {
        let n = self.times.len();
        if n == 1 || t <= self.times[0] {
            return self.values[0];
        }
        if t >= self.times[n - 1] {
            return self.values[n - 1];
        }
        // The key interval holding t.
        let k = self.times.partition_point(|&x| x <= t) - 1;
        let (t0, t1) = (self.times[k], self.times[k + 1]);
        let u = ((t - t0) / (t1 - t0)).clamp(0.0, 1.0);
        let (a, b) = (self.values[k], self.values[k + 1]);
        match (self.interpolation, a, b) {
            (Interpolation::Step, _, _) => a,
            (Interpolation::Linear, Value::Vec(a), Value::Vec(b)) => Value::Vec(a.lerp(b, u)),
            (Interpolation::Smooth, Value::Vec(a), Value::Vec(b)) => {
                let vec = |i: usize| match self.values[i] {
                    Value::Vec(v) => v,
                    Value::Rotation(_) => Vec3::ZERO,
                };
                // End tangents by reflection: the spline starts and ends
                // along the first and last segments.
                let p0 = if k == 0 { a * 2.0 - b } else { vec(k - 1) };
                let p3 = if k + 2 < n { vec(k + 2) } else { b * 2.0 - a };
                Value::Vec(catmull_rom(p0, a, b, p3, u))
            }
            (i, Value::Rotation(a), Value::Rotation(b)) => {
                let u = if i == Interpolation::Smooth {
                    u * u * (3.0 - 2.0 * u)
                } else {
                    u
                };
                Value::Rotation(a.slerp(b, u).normalize())
            }
            // Mixed kinds are refused by `Animation::validate`.
            _ => a,
        }
    }
}

/// An animation: tracks over the scene, and optionally a node hierarchy
/// whose animated transforms place objects, lights and the camera (glTF's
/// model), played at `fps` for `duration` seconds.
#[derive(Clone, Debug, PartialEq)]
pub struct Animation {
    /// Frames per second: frame `f` is at `f / fps` seconds.
    pub fps: f32,
    /// Seconds: frames run from time 0 to the last at or before it.
    pub duration: f32,
    /// The tracks, applied in order.
    pub tracks: Vec<Track>,
    /// Evaluated before the tracks, which then apply on top.
    pub nodes: Option<NodeGraph>,
}

/// Most frames an animation may have.
pub const MAX_FRAMES: u32 = 1_000_000;

impl Animation {
    /// Number of frames: frame `f` is at `t = f / fps`, from 0 to the end of
    /// the clip inclusive (`floor(duration * fps) + 1`): a clip Blender
    /// exported with frames 1..48 at 24 fps (keys at 1/24 .. 2 s) has frames
    /// 0..=48 here, frame N at Blender's frame N.
    pub fn frames(&self) -> u32 {
        // The small slack keeps a duration that is a whole number of frames
        // (2 s at 24 fps, rounded in f32) from losing its last one.
        let whole = (self.duration as f64 * self.fps as f64 + 1e-4).floor();
        (whole as u32).saturating_add(1).clamp(1, MAX_FRAMES)
    }

    /// Time of frame `f` in seconds.
    pub fn time(&self, frame: u32) -> f32 {
        (frame as f64 / self.fps as f64) as f32
    }

    /// Sorted, finite keys, targets inside `scene`, values of the right
    /// kind, a positive frame rate and duration, and a node graph that
    /// passes [`NodeGraph::validate`].
    pub fn validate(&self, scene: &Scene) -> Result<(), ValidationError> {
        if !(self.fps.is_finite() && self.fps > 0.0 && self.fps <= 1000.0) {
            return Err(ValidationError::new(
                "animation.fps",
                format!("{} is not in (0, 1000]", self.fps),
            ));
        }
        if !(self.duration.is_finite() && self.duration >= 0.0) {
            return Err(ValidationError::new(
                "animation.duration",
                format!("{} is not a finite duration >= 0", self.duration),
            ));
        }
        if self.duration as f64 * self.fps as f64 > MAX_FRAMES as f64 {
            return Err(ValidationError::new(
                "animation.duration",
                format!("more than {MAX_FRAMES} frames"),
            ));
        }
        for t in &self.tracks {
            let p = |f: &str| format!("{}.{f}", t.name);
            if t.times.is_empty() || t.times.len() != t.values.len() {
                return Err(ValidationError::new(
                    p("keys"),
                    format!(
                        "{} times for {} values (need as many, at least one)",
                        t.times.len(),
                        t.values.len()
                    ),
                ));
            }
            for (k, w) in t.times.windows(2).enumerate() {
                // NaN compares false: checked below, as not finite.
                if w[0] >= w[1] {
                    return Err(ValidationError::new(
                        p(&format!("times[{}]", k + 1)),
                        format!("{} does not come after {}: times must increase", w[1], w[0]),
                    ));
                }
            }
            if let Some(k) = t.times.iter().position(|x| !x.is_finite() || *x < 0.0) {
                return Err(ValidationError::new(
                    p(&format!("times[{k}]")),
                    format!("{} is not a finite time >= 0", t.times[k]),
                ));
            }
            for (k, v) in t.values.iter().enumerate() {
                let ok = match (v, t.target.is_rotation()) {
                    (Value::Vec(v), false) => v.is_finite(),
                    (Value::Rotation(q), true) => q.is_finite() && q.length() > 0.0,
                    _ => false,
                };
                if !ok {
                    return Err(ValidationError::new(
                        p(&format!("values[{k}]")),
                        "is not a finite value of the target's kind",
                    ));
                }
            }
            let in_range = |i: usize, n: usize, what: &str| {
                if i < n {
                    Ok(())
                } else {
                    Err(ValidationError::new(
                        p("target"),
                        format!("{what} {i} does not exist (the scene has {n})"),
                    ))
                }
            };
            match t.target {
                Target::LightPosition(i)
                | Target::LightColor(i)
                | Target::LightIntensity(i)
                | Target::LightDirection(i) => in_range(i, scene.lights.len(), "light")?,
                Target::MaterialAlbedo(i)
                | Target::MaterialKs(i)
                | Target::MaterialN(i)
                | Target::MaterialKr(i) => in_range(i, scene.materials.len(), "material")?,
                Target::ObjectTranslate(i) | Target::ObjectRotate(i) | Target::ObjectScale(i) => {
                    in_range(i, scene.objects.len(), "object")?
                }
                _ => {}
            }
            if let Target::LightDirection(i) = t.target {
                if matches!(scene.lights[i].kind, LightKind::Point) {
                    return Err(ValidationError::new(
                        p("target"),
                        format!("light {i} is a point light: it has no direction"),
                    ));
                }
            }
        }
        if let Some(g) = &self.nodes {
            g.validate(scene)?;
        }
        Ok(())
    }

    /// `base` at time `t`: the node graph's transforms, then every track's
    /// value applied. Object tracks make an object's transform
    /// `T(translate) * M * R(rotate) * S(scale)`, with `M` its transform
    /// in the base scene or, if it hangs from an animated node, the node's
    /// world transform at `t`.
    pub fn scene_at(&self, base: &Scene, t: f32) -> Scene {
        let mut s = base.clone();
        if let Some(g) = &self.nodes {
            g.apply(t, &mut s);
        }
        let mut moves: Vec<(Vec3, Quat, Vec3)> =
            vec![(Vec3::ZERO, Quat::IDENTITY, Vec3::ONE); s.objects.len()];
        let mut moved = vec![false; s.objects.len()];
        for track in &self.tracks {
            let v = track.sample(t);
            let (vec, rot) = match v {
                Value::Vec(v) => (v, Quat::IDENTITY),
                Value::Rotation(q) => (Vec3::ZERO, q),
            };
            match track.target {
                Target::CameraPosition => s.camera.position = vec,
                Target::CameraLookAt => s.camera.look_at = vec,
                Target::CameraHfov => s.camera.hfov_deg = vec.x,
                Target::LightPosition(i) => s.lights[i].position = vec,
                Target::LightDirection(i) => {
                    let d = vec.normalize_or_zero();
                    match &mut s.lights[i].kind {
                        LightKind::Spot { direction, .. }
                        | LightKind::Directional { direction } => *direction = d,
                        LightKind::Point => {}
                    }
                }
                Target::LightColor(i) => s.lights[i].color = vec.max(Vec3::ZERO),
                Target::LightIntensity(i) => s.lights[i].intensity = vec.x.max(0.0),
                Target::MaterialAlbedo(i) => s.materials[i].albedo = vec.max(Vec3::ZERO),
                Target::MaterialKs(i) => s.materials[i].ks = vec.x.max(0.0),
                Target::MaterialN(i) => s.materials[i].n = vec.x.max(0.0),
                Target::MaterialKr(i) => s.materials[i].kr = vec.x.max(0.0),
                Target::ObjectTranslate(i) => {
                    moves[i].0 = vec;
                    moved[i] = true;
                }
                Target::ObjectRotate(i) => {
                    moves[i].1 = rot;
                    moved[i] = true;
                }
                Target::ObjectScale(i) => {
                    moves[i].2 = vec;
                    moved[i] = true;
                }
            }
        }
        for (i, o) in s.objects.iter_mut().enumerate() {
            if moved[i] {
                let (tr, r, sc) = moves[i];
                o.world_from_object = Affine3A::from_translation(tr)
                    * o.world_from_object
                    * Affine3A::from_scale_rotation_translation(sc, r, Vec3::ZERO);
            }
        }
        s
    }

    /// The objects some track moves, or that hang from an animated node.
    pub fn moving_objects(&self) -> Vec<usize> {
        let mut v: Vec<usize> = self
            .tracks
            .iter()
            .filter_map(|t| match t.target {
                Target::ObjectTranslate(i) | Target::ObjectRotate(i) | Target::ObjectScale(i) => {
                    Some(i)
                }
                _ => None,
            })
            .collect();
        if let Some(g) = &self.nodes {
            v.extend(g.moving_objects());
        }
        v.sort_unstable();
        v.dedup();
        v
    }

    /// World bounds of `base` over every frame of the animation: the box a
    /// light mesh must cover so that every frame uses the same lattice
    /// (frame k rendered alone or in a sequence gives the same pixels).
    pub fn bounds(&self, base: &Scene) -> Aabb {
        let moving = self.moving_objects();
        let mut b = base.bounds();
        for f in 0..self.frames() {
            let s = self.scene_at(base, self.time(f));
            for &i in &moving {
                b = b.union(object_bounds(&s, i));
            }
        }
        b
    }
}

/// World bounds of object `i` of `scene`.
pub fn object_bounds(scene: &Scene, i: usize) -> Aabb {
    let o = &scene.objects[i];
    let local = match &o.shape {
        Shape::Mesh(m) => m.bounds(),
        Shape::Sphere(s) => s.bounds(),
    };
    local.transformed(&o.world_from_object)
}

/// What one frame of a [`Sequence`] cost and reused.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct FrameStats {
    /// The frame's number in the animation.
    pub frame: u32,
    /// Seconds into the animation.
    pub time: f32,
    /// Seconds building the acceleration structure (the first frame) or
    /// moving instances and rebuilding its top level (later frames).
    pub accel_seconds: f64,
    /// Seconds carrying the light mesh over to this frame.
    pub mesh_update_seconds: f64,
    /// Seconds rendering the frame.
    pub render_seconds: f64,
    /// Objects whose transform changed since the previous frame.
    pub objects_moved: usize,
    /// Lights whose position (or, for a directional light, direction)
    /// changed since the previous frame, when the mesh was carried over.
    pub lights_moved: u32,
    /// Light points whose masks were carried over from the previous frame
    /// (some with bits retraced).
    pub masks_reused: u64,
    /// Of the previous frame's masks, those dropped because a moved object
    /// could cross more than [`crate::lightmesh::RETRACE_MAX_SHARE`] of
    /// their segments.
    pub masks_invalidated: u64,
    /// `masks_invalidated` over the previous frame's masks.
    pub invalidated_share: f64,
    /// Of the reused masks, those with bits retraced because a moved object
    /// could cross their segments.
    pub masks_retraced: u64,
    /// `masks_retraced` over the previous frame's masks.
    pub retraced_share: f64,
    /// The bits retraced on those masks (one shadow segment each).
    pub bits_retraced: u64,
    /// `bits_retraced` over the previous frame's bits (its masks times the
    /// lights).
    pub bits_retraced_share: f64,
    /// Masks traced while rendering this frame (new light points, and
    /// dropped ones needed again).
    pub masks_computed: u64,
    /// Shadow segments retracing moved lights' bits on reused points.
    pub segments_moved_lights: u64,
    /// Rays of every kind traced by the render.
    pub rays: u64,
    /// CPU seconds of the render by phase of LMM (zero for other methods).
    pub lmm_cpu: LmmTimes,
}

/// Whether `a` and `b` shadow alike: the same position, or for a
/// directional light the same direction.
fn same_shadows(a: &Light, b: &Light) -> bool {
    match (a.kind, b.kind) {
        (LightKind::Directional { direction: d }, LightKind::Directional { direction: e }) => {
            d == e
        }
        _ => a.position == b.position,
    }
}

/// Renders an animation's frames in any increasing order, keeping the
/// acceleration structure (instances moved, top level rebuilt) and the
/// light mesh ([`LightMesh::next_frame`]) from one frame to the next.
///
/// The mesh covers the box the geometry occupies over the whole animation,
/// with the step of the base scene's objects, whatever frames are
/// rendered: frame k is the same image rendered after other frames or
/// alone.
pub struct Sequence<'a> {
    base: &'a Scene,
    animation: &'a Animation,
    settings: RenderSettings,
    mesh_settings: LightMeshSettings,
    from_scratch: bool,
    prev: Option<Scene>,
    accel: Option<SceneAccel>,
    mesh: Option<LightMesh>,
}

impl<'a> Sequence<'a> {
    /// `base` with `animation` (validated against it), rendered with
    /// `settings`; `from_scratch` gives every frame a fresh mesh (to
    /// measure what reuse saves).
    pub fn new(
        base: &'a Scene,
        animation: &'a Animation,
        settings: RenderSettings,
        from_scratch: bool,
    ) -> Result<Self, ValidationError> {
        animation.validate(base)?;
        let mut mesh_settings = base.light_mesh.clone();
        if settings.method.uses_mesh() {
            if mesh_settings.bounds.is_none() {
                mesh_settings.bounds = Some(animation.bounds(base));
            }
            if mesh_settings.step.is_none() && mesh_settings.penumbra.is_none() {
                let mut probe = base.clone();
                probe.light_mesh = mesh_settings.clone();
                mesh_settings.step = LightMesh::for_scene(&probe)?.outer().map(|p| p.step);
            }
            // The adaptive mesh's pyramid depth from the first frame's
            // lights, for every frame.
            if mesh_settings.levels.is_none() {
                mesh_settings.levels =
                    crate::lightmesh::resolve_settings(base, &mesh_settings).levels;
            }
        }
        Ok(Self {
            base,
            animation,
            settings,
            mesh_settings,
            from_scratch,
            prev: None,
            accel: None,
            mesh: None,
        })
    }

    /// The light mesh parameters every frame uses.
    pub fn mesh_settings(&self) -> &LightMeshSettings {
        &self.mesh_settings
    }

    /// The scene of `frame` as [`Sequence::render`] renders it: the
    /// animation's pose at the frame's time, with the light mesh parameters
    /// every frame shares ([`Sequence::mesh_settings`]: bounds over the whole
    /// animation, the base scene's step). A renderer given this scene alone
    /// (the CPU's, or the GPU's) draws the frame on the sequence's lattice,
    /// which does not follow the moving objects' bounds from frame to frame.
    pub fn scene(&self, frame: u32) -> Scene {
        let mut scene = self
            .animation
            .scene_at(self.base, self.animation.time(frame));
        scene.light_mesh = self.mesh_settings.clone();
        scene
    }

    /// Renders `frame` on the current rayon pool (`rows` counts finished
    /// rows, for a progress bar).
    pub fn render(
        &mut self,
        frame: u32,
        rows: &AtomicUsize,
    ) -> Result<(Film, FrameStats), ValidationError> {
        let time = self.animation.time(frame);
        let scene = self.scene(frame);
        scene.validate().map_err(|e| ValidationError {
            path: format!("frame {frame} ({time} s): {}", e.path),
            message: e.message,
        })?;
        let mut st = FrameStats {
            frame,
            time,
            ..Default::default()
        };
        let t = Instant::now();
        let moved: Vec<usize> = match &self.prev {
            Some(p) => (0..scene.objects.len())
                .filter(|&i| scene.objects[i].world_from_object != p.objects[i].world_from_object)
                .collect(),
            None => Vec::new(),
        };
        match &mut self.accel {
            None => self.accel = Some(SceneAccel::build(&scene)),
            Some(acc) if !moved.is_empty() => {
                let moves: Vec<(usize, Affine3A)> = moved
                    .iter()
                    .map(|&i| (i, scene.objects[i].world_from_object))
                    .collect();
                acc.set_transforms(&moves);
                acc.rebuild_top();
            }
            Some(_) => {}
        }
        let accel = self.accel.as_ref().expect("built above");
        st.accel_seconds = t.elapsed().as_secs_f64();
        st.objects_moved = moved.len();

        let t = Instant::now();
        if self.settings.method.uses_mesh() {
            let carried = match (self.mesh.take(), &self.prev) {
                (Some(m), Some(p)) if !self.from_scratch => Some((m, p)),
                _ => None,
            };
            self.mesh = Some(match carried {
                // As a render of the frame alone builds it.
                None => LightMesh::for_scene(&scene)?,
                Some((m, p)) => {
                    let before = m.counters().computed;
                    let lights_moved = scene
                        .lights
                        .iter()
                        .zip(&p.lights)
                        .filter(|(a, b)| !same_shadows(a, b))
                        .count();
                    if moved.is_empty() && lights_moved == 0 {
                        st.masks_reused = before;
                        m
                    } else {
                        let swept: Vec<Aabb> = moved
                            .iter()
                            .map(|&i| object_bounds(p, i).union(object_bounds(&scene, i)))
                            .collect();
                        let lights = crate::lightmesh::resolved_lights(&scene);
                        let change = FrameChange {
                            lights: &lights,
                            swept: &swept,
                        };
                        let (next, reuse) = m.next_frame(&change, accel)?;
                        st.masks_reused = reuse.kept;
                        st.masks_invalidated = reuse.invalidated;
                        st.lights_moved = reuse.lights_moved;
                        st.segments_moved_lights = reuse.segments;
                        st.masks_retraced = reuse.masks_retraced;
                        st.bits_retraced = reuse.bits_retraced;
                        if before > 0 {
                            let bits = before as f64 * scene.lights.len().max(1) as f64;
                            st.invalidated_share = reuse.invalidated as f64 / before as f64;
                            st.retraced_share = reuse.masks_retraced as f64 / before as f64;
                            st.bits_retraced_share = reuse.bits_retraced as f64 / bits;
                        }
                        next
                    }
                }
            });
        }
        st.mesh_update_seconds = t.elapsed().as_secs_f64();

        let t = Instant::now();
        let options = crate::integrator::RenderOptions {
            mesh: self.mesh.as_ref(),
            progress: Some(rows),
            ..Default::default()
        };
        let crate::integrator::RenderOutput {
            film,
            rays: counts,
            lmm,
        } = render_with(&scene, accel, &self.settings, options)?;
        st.render_seconds = t.elapsed().as_secs_f64();
        st.rays = counts.total();
        st.lmm_cpu = lmm.time;
        st.masks_computed = lmm.mesh.computed.saturating_sub(st.masks_reused);
        self.prev = Some(scene);
        Ok((film, st))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn track(interpolation: Interpolation, times: &[f32], values: &[f32]) -> Track {
        Track {
            target: Target::CameraHfov,
            interpolation,
            times: times.to_vec(),
            values: values.iter().map(|&x| Value::Vec(Vec3::splat(x))).collect(),
            name: "t".into(),
        }
    }

    fn x(v: Value) -> f32 {
        match v {
            Value::Vec(v) => v.x,
            Value::Rotation(_) => f32::NAN,
        }
    }

    #[test]
    fn linear_step_and_smooth_interpolation() {
        let l = track(Interpolation::Linear, &[0.0, 1.0, 3.0], &[0.0, 10.0, 30.0]);
        assert_eq!(x(l.sample(-1.0)), 0.0);
        assert_eq!(x(l.sample(0.5)), 5.0);
        assert_eq!(x(l.sample(2.0)), 20.0);
        assert_eq!(x(l.sample(9.0)), 30.0);
        let s = track(Interpolation::Step, &[0.0, 1.0], &[1.0, 2.0]);
        assert_eq!([x(s.sample(0.99)), x(s.sample(1.0))], [1.0, 2.0]);
        // Catmull-Rom passes through the keys and, on collinear keys
        // evenly spaced, is the straight line.
        let c = track(
            Interpolation::Smooth,
            &[0.0, 1.0, 2.0, 3.0],
            &[0.0, 1.0, 2.0, 3.0],
        );
        for t in [0.0f32, 0.25, 1.0, 1.7, 3.0] {
            assert!((x(c.sample(t)) - t).abs() < 1e-5, "{t}");
        }
        let c = track(Interpolation::Smooth, &[0.0, 1.0, 2.0], &[0.0, 1.0, 0.0]);
        assert_eq!(x(c.sample(1.0)), 1.0);
        assert!(
            x(c.sample(0.5)) > 0.5,
            "smooth overshoots the chord towards the peak"
        );
    }

    #[test]
    fn rotations_slerp() {
        let t = Track {
            target: Target::ObjectRotate(0),
            interpolation: Interpolation::Linear,
            times: vec![0.0, 1.0],
            values: vec![
                Value::Rotation(Quat::IDENTITY),
                Value::Rotation(Quat::from_rotation_y(std::f32::consts::FRAC_PI_2)),
            ],
            name: "r".into(),
        };
        let Value::Rotation(q) = t.sample(0.5) else {
            panic!()
        };
        let (axis, angle) = q.to_axis_angle();
        assert!((angle - std::f32::consts::FRAC_PI_4).abs() < 1e-5 && axis.y > 0.99);
    }
}

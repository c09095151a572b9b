//! A node hierarchy with animated transforms: glTF 2.0's animation model.
//!
//! Each node has a transform relative to its parent; channels animate the
//! translation, rotation or scale of single nodes; objects, lights and the
//! camera hang from nodes and follow their world transforms. Object tracks
//! (`T * base * R * S` per object) cannot express a moving parent carrying
//! its children, which is what a file exported from Blender needs.
//!
//!
//! Channels and their sampling are [`super::channel`]'s.

use std::collections::HashMap;

use glam::{Affine3A, Quat, Vec3};

use super::Value;
use super::channel::{NodeChannel, NodePath};
use crate::error::ValidationError;
use crate::scene::{LightKind, Scene};

/// A node's transform relative to its parent when nothing animates it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Rest {
    /// Translation, rotation (any non-zero length: normalised when used) and
    /// scale: `T * R * S`. Animated nodes must have this form.
    Trs {
        /// `T`, relative to the parent.
        translation: Vec3,
        /// `R`, a quaternion.
        rotation: Quat,
        /// `S`, per axis.
        scale: Vec3,
    },
    /// Any affine transform; such a node cannot be animated.
    Matrix(Affine3A),
}

/// One node of a [`NodeGraph`].
#[derive(Clone, Debug, PartialEq)]
pub struct Node {
    /// Always an earlier node: parents come first.
    pub parent: Option<usize>,
    /// Its transform relative to the parent when nothing animates it.
    pub rest: Rest,
    /// For errors (`nodes[3] ("Arm")`).
    pub name: String,
}

/// Nodes (parents first), their channels, and what hangs from them:
/// objects and lights by their index in the scene, the camera by its node.
/// Only what sits under an animated node is moved; everything else keeps
/// the base scene's placement.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct NodeGraph {
    /// The nodes, parents before their children.
    pub nodes: Vec<Node>,
    /// The keys of the animated node properties.
    pub channels: Vec<NodeChannel>,
    /// `(object index, node)`: the object's `world_from_object` is the
    /// node's world transform.
    pub objects: Vec<(usize, usize)>,
    /// `(light index, node)`: the light sits at the node's origin; a spot or
    /// directional light points along the node's -Z.
    pub lights: Vec<(usize, usize)>,
    /// The node of the scene's camera, if it hangs from one: the camera
    /// sits at its origin, looks along its -Z with its +Y up.
    pub camera: Option<usize>,
}

/// Smallest magnitude of an animated node's scale components. A scale
/// animated to zero (Blender's way of hiding an object) becomes this, so
/// that every frame's transforms stay invertible: the object shrinks to a
/// speck instead of vanishing.
pub const MIN_SCALE: f32 = 1e-4;

/// `scale` with every component at least [`MIN_SCALE`] in magnitude (the
/// sign kept; zero becomes `+MIN_SCALE`).
pub fn usable_scale(scale: Vec3) -> Vec3 {
    let c = |x: f32| {
        if x.abs() < MIN_SCALE {
            MIN_SCALE.copysign(x)
        } else {
            x
        }
    };
    Vec3::new(c(scale.x), c(scale.y), c(scale.z))
}

/// `T * R * S` of an animated node: the rotation normalised, the scale
/// through [`usable_scale`]. Importers place objects under animated nodes
/// with this, so that the base scene is the animation's rest pose exactly.
pub fn trs_local(translation: Vec3, rotation: Quat, scale: Vec3) -> Affine3A {
    Affine3A::from_scale_rotation_translation(
        usable_scale(scale),
        rotation.normalize(),
        translation,
    )
}

/// Position, look-at point and up vector of a camera at the origin of
/// `world_from_camera`, looking along its -Z with its +Y up (glTF's
/// convention); `None` where the transform cannot place a camera (singular
/// or not finite). The look-at point is at least 1 unit ahead, further far
/// from the origin so that it stays distinct from the position in `f32`.
pub fn camera_pose(world_from_camera: &Affine3A) -> Option<(Vec3, Vec3, Vec3)> {
    let position = world_from_camera.transform_point3(Vec3::ZERO);
    let forward = world_from_camera
        .transform_vector3(Vec3::NEG_Z)
        .normalize_or_zero();
    let up = world_from_camera
        .transform_vector3(Vec3::Y)
        .normalize_or_zero();
    let usable = position.is_finite()
        && forward != Vec3::ZERO
        && up != Vec3::ZERO
        && forward.cross(up).length_squared() > 1e-6;
    if !usable {
        return None;
    }
    let step = position.abs().max_element().max(1.0) * 1e-3 + 1.0;
    Some((position, position + forward * step, up))
}

/// Position and direction (-Z, normalised; zero if singular) of a light at
/// the origin of `world_from_light`.
pub fn light_pose(world_from_light: &Affine3A) -> (Vec3, Vec3) {
    (
        world_from_light.transform_point3(Vec3::ZERO),
        world_from_light
            .transform_vector3(Vec3::NEG_Z)
            .normalize_or_zero(),
    )
}

impl NodeGraph {
    /// Time of the last key of any channel (0 without channels).
    pub fn duration(&self) -> f32 {
        self.channels
            .iter()
            .map(NodeChannel::end)
            .fold(0.0, f32::max)
    }

    /// Per node: whether a channel animates it or one of its ancestors.
    pub fn moving(&self) -> Vec<bool> {
        let n = self.nodes.len();
        let mut moving = vec![false; n];
        for c in &self.channels {
            if let Some(m) = moving.get_mut(c.node) {
                *m = true;
            }
        }
        for i in 0..n {
            if let Some(p) = self.nodes[i].parent {
                if p < i && moving[p] {
                    moving[i] = true;
                }
            }
        }
        moving
    }

    /// Every node's world transform at time `t`: each channel's value
    /// replaces its property of the node's rest transform, and transforms
    /// compose down the hierarchy, `world = world(parent) * local`.
    pub fn world_at(&self, t: f32) -> Vec<Affine3A> {
        let mut trs: Vec<Option<(Vec3, Quat, Vec3)>> = self
            .nodes
            .iter()
            .map(|n| match n.rest {
                Rest::Trs {
                    translation,
                    rotation,
                    scale,
                } => Some((translation, rotation, scale)),
                Rest::Matrix(_) => None,
            })
            .collect();
        for c in &self.channels {
            let Some(Some(x)) = trs.get_mut(c.node) else {
                continue;
            };
            match (c.path, c.sample(t)) {
                (NodePath::Translation, Value::Vec(v)) => x.0 = v,
                (NodePath::Rotation, Value::Rotation(q)) => x.1 = q,
                (NodePath::Scale, Value::Vec(v)) => x.2 = v,
                // Mixed kinds are refused by `validate`.
                _ => {}
            }
        }
        let mut world: Vec<Affine3A> = Vec::with_capacity(self.nodes.len());
        for (i, node) in self.nodes.iter().enumerate() {
            let local = match (node.rest, trs[i]) {
                (_, Some((t, r, s))) => trs_local(t, r, s),
                (Rest::Matrix(m), None) => m,
                (Rest::Trs { .. }, None) => Affine3A::IDENTITY,
            };
            world.push(match node.parent {
                Some(p) if p < i => world[p] * local,
                _ => local,
            });
        }
        world
    }

    /// Moves what hangs from animated nodes in `scene` to its place at time
    /// `t`; the rest is left as it is.
    pub fn apply(&self, t: f32, scene: &mut Scene) {
        if self.channels.is_empty() {
            return;
        }
        let moving = self.moving();
        let world = self.world_at(t);
        let moves = |n: usize| moving.get(n).copied().unwrap_or(false);
        for &(o, n) in &self.objects {
            if let (true, Some(obj)) = (moves(n), scene.objects.get_mut(o)) {
                obj.world_from_object = world[n];
            }
        }
        for &(l, n) in &self.lights {
            let Some(light) = scene.lights.get_mut(l).filter(|_| moves(n)) else {
                continue;
            };
            let (position, direction) = light_pose(&world[n]);
            light.position = position;
            match &mut light.kind {
                LightKind::Spot { direction: d, .. } | LightKind::Directional { direction: d }
                    if direction != Vec3::ZERO =>
                {
                    *d = direction
                }
                _ => {}
            }
        }
        if let Some(n) = self.camera.filter(|&n| moves(n)) {
            if let Some((position, look_at, up)) = camera_pose(&world[n]) {
                let c = &mut scene.camera;
                (c.position, c.look_at, c.up) = (position, look_at, up);
            }
        }
    }

    /// The scene's objects that hang from an animated node (or below one).
    pub fn moving_objects(&self) -> Vec<usize> {
        let moving = self.moving();
        self.objects
            .iter()
            .filter(|&&(_, n)| moving.get(n).copied().unwrap_or(false))
            .map(|&(o, _)| o)
            .collect()
    }

    /// The graph placed in a larger scene: a new root node (`name`, the
    /// fixed transform `world_from_root`) above its roots, its objects
    /// numbered from `objects` on, its lights from `lights` on (`None`:
    /// its lights were left out, and so are their bindings).
    pub fn placed(
        self,
        world_from_root: Affine3A,
        name: impl Into<String>,
        objects: usize,
        lights: Option<usize>,
    ) -> NodeGraph {
        let mut nodes = Vec::with_capacity(self.nodes.len() + 1);
        nodes.push(Node {
            parent: None,
            rest: Rest::Matrix(world_from_root),
            name: name.into(),
        });
        nodes.extend(self.nodes.into_iter().map(|n| Node {
            parent: Some(n.parent.map_or(0, |p| p + 1)),
            ..n
        }));
        NodeGraph {
            nodes,
            channels: self
                .channels
                .into_iter()
                .map(|c| NodeChannel {
                    node: c.node + 1,
                    ..c
                })
                .collect(),
            objects: self
                .objects
                .into_iter()
                .map(|(o, n)| (o + objects, n + 1))
                .collect(),
            lights: match lights {
                Some(first) => self
                    .lights
                    .into_iter()
                    .map(|(l, n)| (l + first, n + 1))
                    .collect(),
                None => Vec::new(),
            },
            camera: self.camera.map(|n| n + 1),
        }
    }

    /// Appends `other`'s nodes, channels and bindings (its camera is not
    /// taken: the caller chooses the scene's camera). Returns the index
    /// `other`'s first node has here.
    pub fn extend(&mut self, other: NodeGraph) -> usize {
        let offset = self.nodes.len();
        self.nodes.extend(other.nodes.into_iter().map(|n| Node {
            parent: n.parent.map(|p| p + offset),
            ..n
        }));
        self.channels
            .extend(other.channels.into_iter().map(|c| NodeChannel {
                node: c.node + offset,
                ..c
            }));
        self.objects
            .extend(other.objects.into_iter().map(|(o, n)| (o, n + offset)));
        self.lights
            .extend(other.lights.into_iter().map(|(l, n)| (l, n + offset)));
        offset
    }

    /// Parents before children, finite rest transforms, channels on nodes
    /// that exist and have TRS rest transforms, at most one channel per
    /// node property, sorted finite times, as many values as the
    /// interpolation needs, of the property's kind (rotations non-zero),
    /// and bindings to objects, lights and nodes that exist, each object
    /// and light bound once.
    pub fn validate(&self, scene: &Scene) -> Result<(), ValidationError> {
        let n = self.nodes.len();
        for (i, node) in self.nodes.iter().enumerate() {
            let p = |f: &str| format!("{}.{f}", node.name);
            if let Some(q) = node.parent {
                if q >= i {
                    return Err(ValidationError::new(
                        p("parent"),
                        format!("node {q} does not come before node {i} (parents come first)"),
                    ));
                }
            }
            match node.rest {
                Rest::Trs {
                    translation,
                    rotation,
                    scale,
                } => {
                    if !(translation.is_finite() && scale.is_finite()) {
                        return Err(ValidationError::new(
                            p("rest"),
                            "translation or scale is not finite",
                        ));
                    }
                    if !(rotation.is_finite() && rotation.length() > 0.0) {
                        return Err(ValidationError::new(
                            p("rest.rotation"),
                            format!("{rotation} is not a finite non-zero quaternion"),
                        ));
                    }
                }
                Rest::Matrix(m) => {
                    if !(m.matrix3.is_finite() && m.translation.is_finite()) {
                        return Err(ValidationError::new(p("rest"), "matrix is not finite"));
                    }
                }
            }
        }
        let mut seen: HashMap<(usize, NodePath), usize> = HashMap::new();
        for (c, ch) in self.channels.iter().enumerate() {
            let p = |f: &str| format!("{}.{f}", ch.name);
            let Some(node) = self.nodes.get(ch.node) else {
                return Err(ValidationError::new(
                    p("node"),
                    format!("node {} does not exist (the graph has {n})", ch.node),
                ));
            };
            if let Rest::Matrix(_) = node.rest {
                return Err(ValidationError::new(
                    p("node"),
                    format!(
                        "{} has a matrix: only nodes with translation, rotation and scale can be animated",
                        node.name
                    ),
                ));
            }
            if let Some(&first) = seen.get(&(ch.node, ch.path)) {
                return Err(ValidationError::new(
                    p("node"),
                    format!(
                        "{}.{} is animated twice (also by {})",
                        node.name,
                        ch.path.name(),
                        self.channels[first].name
                    ),
                ));
            }
            seen.insert((ch.node, ch.path), c);
            if ch.times.is_empty() {
                return Err(ValidationError::new(p("times"), "no keys"));
            }
            for (k, w) in ch.times.windows(2).enumerate() {
                // NaN compares false: checked below, as not finite.
                if w[0] >= w[1] {
                    return Err(ValidationError::new(
                        p(&format!("times[{}]", k + 1)),
                        format!("{} does not come after {}: times must increase", w[1], w[0]),
                    ));
                }
            }
            if let Some(k) = ch.times.iter().position(|x| !x.is_finite() || *x < 0.0) {
                return Err(ValidationError::new(
                    p(&format!("times[{k}]")),
                    format!("{} is not a finite time >= 0", ch.times[k]),
                ));
            }
            let per_key = ch.interpolation.values_per_key();
            if ch.values.len() != per_key * ch.times.len() {
                return Err(ValidationError::new(
                    p("values"),
                    format!(
                        "{} values for {} keys ({} needs {per_key} per key)",
                        ch.values.len(),
                        ch.times.len(),
                        ch.interpolation.name()
                    ),
                ));
            }
            for (k, v) in ch.values.iter().enumerate() {
                let tangent = per_key == 3 && k % 3 != 1;
                let ok = match (ch.path, v) {
                    (NodePath::Rotation, Value::Rotation(q)) => {
                        q.is_finite() && (tangent || q.length() > 0.0)
                    }
                    (NodePath::Translation | NodePath::Scale, Value::Vec(v)) => v.is_finite(),
                    _ => false,
                };
                if !ok {
                    return Err(ValidationError::new(
                        p(&format!("values[{k}]")),
                        format!(
                            "is not a finite {} value{}",
                            ch.path.name(),
                            if ch.path == NodePath::Rotation {
                                " (a quaternion of non-zero length)"
                            } else {
                                ""
                            }
                        ),
                    ));
                }
            }
        }
        let bindings = [
            ("objects", &self.objects, scene.objects.len()),
            ("lights", &self.lights, scene.lights.len()),
        ];
        for (what, list, count) in bindings {
            let mut bound = vec![false; count];
            for (k, &(i, node)) in list.iter().enumerate() {
                let p = format!("animation.nodes.{what}[{k}]");
                if i >= count {
                    return Err(ValidationError::new(
                        p,
                        format!("{what} {i} does not exist (the scene has {count})"),
                    ));
                }
                if node >= n {
                    return Err(ValidationError::new(
                        p,
                        format!("node {node} does not exist (the graph has {n})"),
                    ));
                }
                if std::mem::replace(&mut bound[i], true) {
                    return Err(ValidationError::new(
                        p,
                        format!("{what} {i} hangs from two nodes"),
                    ));
                }
            }
        }
        if let Some(c) = self.camera {
            if c >= n {
                return Err(ValidationError::new(
                    "animation.nodes.camera",
                    format!("node {c} does not exist (the graph has {n})"),
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use std::f32::consts::FRAC_PI_2;
    use std::sync::Arc;

    use super::*;
    use crate::animation::Animation;
    use crate::camera::Camera;
    use crate::scene::{Light, Material, Object, Shape};
    use crate::shape::TriangleMesh;

    use crate::animation::channel::NodeInterpolation;
    use crate::animation::channel::tests::{channel, close, vecs};

    fn square() -> Shape {
        Shape::Mesh(Arc::new(TriangleMesh::new(
            vec![
                Vec3::new(-0.5, -0.5, 0.0),
                Vec3::new(0.5, -0.5, 0.0),
                Vec3::new(0.5, 0.5, 0.0),
            ],
            vec![[0, 1, 2]],
        )))
    }

    fn scene(objects: usize) -> Scene {
        Scene {
            name: "t".into(),
            camera: Camera {
                position: Vec3::new(0.0, 0.0, 10.0),
                look_at: Vec3::ZERO,
                up: Vec3::Y,
                hfov_deg: 40.0,
                width: 8,
                height: 8,
            },
            background: Vec3::ZERO,
            max_depth: 2,
            materials: vec![Material::diffuse("white", Vec3::ONE)],
            objects: (0..objects)
                .map(|i| Object {
                    name: format!("o{i}"),
                    shape: square(),
                    material: 0,
                    world_from_object: Affine3A::IDENTITY,
                })
                .collect(),
            lights: vec![Light {
                kind: LightKind::Spot {
                    direction: Vec3::NEG_Z,
                    inner_cone: 0.2,
                    outer_cone: 0.5,
                },
                ..Light::point(Vec3::ZERO, Vec3::ONE, 1.0)
            }],
            soft_light_radius: None,
            light_mesh: Default::default(),
        }
    }

    fn trs(translation: Vec3) -> Rest {
        Rest::Trs {
            translation,
            rotation: Quat::IDENTITY,
            scale: Vec3::ONE,
        }
    }

    /// A parent moving along +X (1 m/s) carrying a child, 2 m along +X of
    /// it, that turns about +Z by 90 degrees a second (one step a second);
    /// a still node beside them; object 0 on the child, object 1 on the
    /// still node, the light on the parent, the camera on the child.
    fn graph() -> NodeGraph {
        NodeGraph {
            nodes: vec![
                Node {
                    parent: None,
                    rest: trs(Vec3::ZERO),
                    name: "parent".into(),
                },
                Node {
                    parent: Some(0),
                    rest: trs(Vec3::new(2.0, 0.0, 0.0)),
                    name: "child".into(),
                },
                Node {
                    parent: None,
                    rest: Rest::Matrix(Affine3A::from_translation(Vec3::Y)),
                    name: "still".into(),
                },
            ],
            channels: vec![
                channel(
                    0,
                    NodePath::Translation,
                    NodeInterpolation::Linear,
                    &[0.0, 4.0],
                    vecs(&[[0.0, 0.0, 0.0], [4.0, 0.0, 0.0]]),
                ),
                channel(
                    1,
                    NodePath::Rotation,
                    NodeInterpolation::Step,
                    &[0.0, 1.0, 2.0],
                    [0.0, 1.0, 2.0]
                        .iter()
                        .map(|k| Value::Rotation(Quat::from_rotation_z(k * FRAC_PI_2)))
                        .collect(),
                ),
            ],
            objects: vec![(0, 1), (1, 2)],
            lights: vec![(0, 0)],
            camera: Some(1),
        }
    }

    #[test]
    fn the_hierarchy_composes_parent_first() {
        let g = graph();
        let base = scene(2);
        g.validate(&base).unwrap();
        assert_eq!(g.moving(), [true, true, false]);
        assert_eq!(g.moving_objects(), [0]);
        assert_eq!(g.duration(), 4.0);
        let mut s = base.clone();
        g.apply(1.5, &mut s);
        // Parent at x = 1.5; the child 2 m further, turned 90 degrees (the
        // step key of t = 1): its local +X points along world +Y.
        let w = s.objects[0].world_from_object;
        assert!(close(
            w.transform_point3(Vec3::ZERO),
            Vec3::new(3.5, 0.0, 0.0)
        ));
        assert!(close(w.transform_point3(Vec3::X), Vec3::new(3.5, 1.0, 0.0)));
        // The still node's object keeps the base scene's transform.
        assert_eq!(s.objects[1].world_from_object, Affine3A::IDENTITY);
        // The light rides the parent and keeps pointing along its -Z.
        assert!(close(s.lights[0].position, Vec3::new(1.5, 0.0, 0.0)));
        let LightKind::Spot { direction, .. } = s.lights[0].kind else {
            unreachable!()
        };
        assert!(close(direction, Vec3::NEG_Z));
        // The camera on the child looks along -Z with the child's +Y up,
        // which the turn made world -X.
        assert!(close(s.camera.position, Vec3::new(3.5, 0.0, 0.0)));
        let f = (s.camera.look_at - s.camera.position).normalize();
        assert!(close(f, Vec3::NEG_Z) && close(s.camera.up, Vec3::NEG_X));
        s.validate().unwrap();
    }

    #[test]
    fn tracks_apply_on_top_and_bounds_follow_the_nodes() {
        let a = Animation {
            fps: 2.0,
            duration: 4.0,
            tracks: vec![super::super::Track {
                target: super::super::Target::ObjectTranslate(0),
                interpolation: super::super::Interpolation::Linear,
                times: vec![0.0],
                values: vec![Value::Vec(Vec3::new(0.0, 0.0, 1.0))],
                name: "animation.tracks[0]".into(),
            }],
            nodes: Some(graph()),
        };
        let base = scene(2);
        a.validate(&base).unwrap();
        let s = a.scene_at(&base, 4.0);
        let p = s.objects[0].world_from_object.transform_point3(Vec3::ZERO);
        assert!(close(p, Vec3::new(6.0, 0.0, 1.0)), "{p}");
        assert_eq!(a.moving_objects(), [0]);
        // Frames 0 to 7 (t = 0 to 3.5 s): the node sweeps x from 2 to 5.5
        // and the triangle reaches half a metre further; the last frame
        // has it turned by 180 degrees, its far corner at x = 6.
        let b = a.bounds(&base);
        assert!(b.min.x <= 1.5 + 1e-5 && b.max.x >= 6.0 - 1e-5, "{b:?}");
        assert!(b.max.z >= 1.0 - 1e-6, "the track's lift is inside: {b:?}");
    }

    #[test]
    fn zero_scales_stay_invertible() {
        let mut g = graph();
        g.channels.push(channel(
            1,
            NodePath::Scale,
            NodeInterpolation::Linear,
            &[0.0, 1.0],
            vecs(&[[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]]),
        ));
        let mut s = scene(2);
        g.apply(0.0, &mut s);
        s.validate().unwrap();
        let m = s.objects[0].world_from_object.matrix3;
        assert!((m.determinant() - MIN_SCALE.powi(3)).abs() < 1e-15);
    }

    #[test]
    fn bad_graphs_are_refused_with_their_place() {
        let base = scene(2);
        type Break = Box<dyn Fn(&mut NodeGraph)>;
        let cases: Vec<(Break, &str)> = vec![
            (
                Box::new(|g| g.channels[0].times = vec![4.0, 0.0]),
                "c.times[1]: 0 does not come after 4",
            ),
            (
                Box::new(|g| g.channels[0].times[1] = f32::NAN),
                "c.times[1]: NaN is not a finite time",
            ),
            (
                Box::new(|g| g.channels[0].values.pop().map(drop).unwrap_or(())),
                "c.values: 1 values for 2 keys (LINEAR needs 1 per key)",
            ),
            (
                Box::new(|g| g.channels[0].interpolation = NodeInterpolation::CubicSpline),
                "c.values: 2 values for 2 keys (CUBICSPLINE needs 3 per key)",
            ),
            (
                Box::new(|g| g.channels[1].values[0] = Value::Vec(Vec3::ONE)),
                "c.values[0]: is not a finite rotation value",
            ),
            (
                Box::new(|g| {
                    g.channels[1].values[0] = Value::Rotation(Quat::from_xyzw(0.0, 0.0, 0.0, 0.0))
                }),
                "c.values[0]: is not a finite rotation value",
            ),
            (
                Box::new(|g| g.channels[0].node = 7),
                "c.node: node 7 does not exist (the graph has 3)",
            ),
            (
                Box::new(|g| g.channels[0].node = 2),
                "c.node: still has a matrix",
            ),
            (
                Box::new(|g| g.channels[1].path = NodePath::Translation),
                "c.values[0]: is not a finite translation value",
            ),
            (
                Box::new(|g| {
                    let c = g.channels[0].clone();
                    g.channels.push(c)
                }),
                "c.node: parent.translation is animated twice",
            ),
            (
                Box::new(|g| g.nodes[0].parent = Some(1)),
                "parent.parent: node 1 does not come before node 0",
            ),
            (
                Box::new(|g| g.objects.push((5, 0))),
                "animation.nodes.objects[2]: objects 5 does not exist (the scene has 2)",
            ),
            (
                Box::new(|g| g.objects.push((0, 2))),
                "animation.nodes.objects[2]: objects 0 hangs from two nodes",
            ),
            (
                Box::new(|g| g.lights[0].1 = 3),
                "animation.nodes.lights[0]: node 3 does not exist",
            ),
            (
                Box::new(|g| g.camera = Some(3)),
                "animation.nodes.camera: node 3 does not exist",
            ),
        ];
        for (break_it, want) in cases {
            let mut g = graph();
            break_it(&mut g);
            let e = g.validate(&base).unwrap_err();
            let text = format!("{}: {}", e.path, e.message);
            assert!(
                text.starts_with(want),
                "{text:?} should start with {want:?}"
            );
        }
    }

    #[test]
    fn placing_a_graph_renumbers_it() {
        let root = Affine3A::from_translation(Vec3::new(0.0, 0.0, -5.0));
        let g = graph().placed(root, "imports[0]", 3, None);
        assert_eq!(g.nodes.len(), 4);
        assert_eq!(g.nodes[1].parent, Some(0));
        assert_eq!(g.nodes[2].parent, Some(1));
        assert_eq!(g.objects, [(3, 2), (4, 3)]);
        assert!(g.lights.is_empty());
        assert_eq!(g.camera, Some(2));
        let mut all = graph();
        assert_eq!(all.extend(g), 3);
        assert_eq!(all.channels[2].node, 4);
        assert_eq!(all.objects[2..], [(3, 5), (4, 6)]);
        assert_eq!(all.camera, Some(1));
        let world = all.world_at(2.0);
        // The placed copy's child: the root 5 m back, its parent at x = 2.
        assert!(close(
            world[5].transform_point3(Vec3::ZERO),
            Vec3::new(4.0, 0.0, -5.0)
        ));
        assert_eq!(world[6], root * Affine3A::from_translation(Vec3::Y));
        all.validate(&scene(5)).unwrap();
    }
}

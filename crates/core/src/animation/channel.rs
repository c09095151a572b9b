//! Animation channels: one property of one node, sampled as glTF 2.0 says.
//!
//! Sampling follows the glTF 2.0 specification (section 3.11, "Animations",
//! and appendix C, "Animation Sampler Interpolation Modes"): before the
//! first key a channel holds the first value, after the last key the last
//! value; `LINEAR` rotations are spherical (the shorter way round);
//! `CUBICSPLINE` keys carry an in-tangent, a value and an out-tangent, and
//! rotations are normalised after interpolation.

use glam::{Quat, Vec4};

use super::Value;

/// The node property a channel animates.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum NodePath {
    /// The translation ([`Value::Vec`]).
    Translation,
    /// A quaternion ([`Value::Rotation`]).
    Rotation,
    /// The scale per axis ([`Value::Vec`]).
    Scale,
}

impl NodePath {
    /// The glTF name: `translation`, `rotation`, `scale`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Translation => "translation",
            Self::Rotation => "rotation",
            Self::Scale => "scale",
        }
    }
}

/// How a node channel moves between its keys (glTF's sampler
/// `interpolation`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum NodeInterpolation {
    /// Straight lines; rotations spherical, the shorter way round.
    #[default]
    Linear,
    /// Each key's value held until the next key.
    Step,
    /// Cubic Hermite spline with tangents given per key: the values come in
    /// threes (in-tangent, value, out-tangent).
    CubicSpline,
}

impl NodeInterpolation {
    /// The glTF name: `LINEAR`, `STEP`, `CUBICSPLINE`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Linear => "LINEAR",
            Self::Step => "STEP",
            Self::CubicSpline => "CUBICSPLINE",
        }
    }

    /// Values stored per key.
    pub fn values_per_key(self) -> usize {
        match self {
            Self::CubicSpline => 3,
            _ => 1,
        }
    }
}

/// Keys of one node property.
#[derive(Clone, Debug, PartialEq)]
pub struct NodeChannel {
    /// Index into [`NodeGraph::nodes`](super::NodeGraph::nodes).
    pub node: usize,
    /// The property it animates.
    pub path: NodePath,
    /// How values between keys are found.
    pub interpolation: NodeInterpolation,
    /// Strictly increasing, finite, >= 0 (seconds).
    pub times: Vec<f32>,
    /// One value per key ([`NodeInterpolation::values_per_key`] for cubic
    /// splines: in-tangent, value, out-tangent). Rotations are
    /// [`Value::Rotation`], translations and scales [`Value::Vec`].
    pub values: Vec<Value>,
    /// Where the channel came from, for errors (`animations[0].channels[2]`).
    pub name: String,
}

fn as_vec4(v: Value) -> Vec4 {
    match v {
        Value::Vec(v) => v.extend(0.0),
        Value::Rotation(q) => Vec4::from(q),
    }
}

/// Spherical linear interpolation from `a` to `b` (both unit), the shorter
/// way round (`b` or `-b`, whichever is nearer `a`).
pub fn slerp_shortest(a: Quat, b: Quat, u: f32) -> Quat {
    let (a, mut b) = (Vec4::from(a), Vec4::from(b));
    let mut d = a.dot(b);
    if d < 0.0 {
        b = -b;
        d = -d;
    }
    let v = if d > 0.9995 {
        // Nearly the same rotation: the chord is as good and stays finite.
        a.lerp(b, u)
    } else {
        let theta = d.min(1.0).acos();
        let s = theta.sin();
        a * (((1.0 - u) * theta).sin() / s) + b * ((u * theta).sin() / s)
    };
    Quat::from_vec4(v.normalize())
}

impl NodeChannel {
    /// The value of key `k` (the middle of its three for cubic splines).
    fn key(&self, k: usize) -> Value {
        self.values[k * self.interpolation.values_per_key()
            + (self.interpolation == NodeInterpolation::CubicSpline) as usize]
    }

    /// The value at time `t`: the first key's before it, the last key's
    /// after, interpolated in between as the glTF specification says.
    /// Assumes [`NodeGraph::validate`](super::NodeGraph::validate) passed.
    pub fn sample(&self, t: f32) -> Value {
        let n = self.times.len();
        if n == 1 || t <= self.times[0] {
            return self.key(0);
        }
        if t >= self.times[n - 1] {
            return self.key(n - 1);
        }
        // The key interval holding t.
        let k = self.times.partition_point(|&x| x <= t) - 1;
        let (t0, t1) = (self.times[k], self.times[k + 1]);
        let td = t1 - t0;
        let u = ((t - t0) / td).clamp(0.0, 1.0);
        match self.interpolation {
            NodeInterpolation::Step => self.key(k),
            NodeInterpolation::Linear => match (self.key(k), self.key(k + 1)) {
                (Value::Vec(a), Value::Vec(b)) => Value::Vec(a.lerp(b, u)),
                (Value::Rotation(a), Value::Rotation(b)) => {
                    Value::Rotation(slerp_shortest(a.normalize(), b.normalize(), u))
                }
                (a, _) => a,
            },
            NodeInterpolation::CubicSpline => {
                // Appendix C of the glTF 2.0 specification: the Hermite
                // basis, tangents scaled by the key interval td.
                let (u2, u3) = (u * u, u * u * u);
                let h00 = 2.0 * u3 - 3.0 * u2 + 1.0;
                let h10 = u3 - 2.0 * u2 + u;
                let h01 = -2.0 * u3 + 3.0 * u2;
                let h11 = u3 - u2;
                let v0 = as_vec4(self.values[3 * k + 1]);
                let b0 = as_vec4(self.values[3 * k + 2]);
                let a1 = as_vec4(self.values[3 * k + 3]);
                let v1 = as_vec4(self.values[3 * k + 4]);
                let p = v0 * h00 + b0 * (td * h10) + v1 * h01 + a1 * (td * h11);
                match self.key(k) {
                    Value::Vec(_) => Value::Vec(p.truncate()),
                    Value::Rotation(q) => {
                        let p = p.normalize_or_zero();
                        // A spline through zero has no rotation: hold the key.
                        Value::Rotation(if p == Vec4::ZERO {
                            q.normalize()
                        } else {
                            Quat::from_vec4(p)
                        })
                    }
                }
            }
        }
    }

    /// Time of the last key.
    pub fn end(&self) -> f32 {
        self.times.last().copied().unwrap_or(0.0)
    }
}

#[cfg(test)]
pub(super) mod tests {
    use std::f32::consts::{FRAC_PI_2, FRAC_PI_4};

    use glam::Vec3;

    use super::*;

    pub(crate) fn vecs(v: &[[f32; 3]]) -> Vec<Value> {
        v.iter().map(|&a| Value::Vec(Vec3::from(a))).collect()
    }

    pub(crate) fn channel(
        node: usize,
        path: NodePath,
        interpolation: NodeInterpolation,
        times: &[f32],
        values: Vec<Value>,
    ) -> NodeChannel {
        NodeChannel {
            node,
            path,
            interpolation,
            times: times.to_vec(),
            values,
            name: "c".into(),
        }
    }

    fn vec(v: Value) -> Vec3 {
        match v {
            Value::Vec(v) => v,
            Value::Rotation(_) => Vec3::NAN,
        }
    }

    fn rot(v: Value) -> Quat {
        match v {
            Value::Rotation(q) => q,
            Value::Vec(_) => Quat::NAN,
        }
    }

    pub(crate) fn close(a: Vec3, b: Vec3) -> bool {
        (a - b).abs().max_element() < 1e-5
    }

    #[test]
    fn linear_and_step_hold_the_ends() {
        let c = channel(
            0,
            NodePath::Translation,
            NodeInterpolation::Linear,
            &[1.0, 2.0, 4.0],
            vecs(&[[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [2.0, 4.0, 0.0]]),
        );
        assert_eq!(vec(c.sample(0.0)), Vec3::ZERO);
        assert_eq!(vec(c.sample(1.5)), Vec3::new(1.0, 0.0, 0.0));
        assert_eq!(vec(c.sample(3.0)), Vec3::new(2.0, 2.0, 0.0));
        assert_eq!(vec(c.sample(9.0)), Vec3::new(2.0, 4.0, 0.0));
        let s = NodeChannel {
            interpolation: NodeInterpolation::Step,
            ..c
        };
        assert_eq!(vec(s.sample(1.99)), Vec3::ZERO);
        assert_eq!(vec(s.sample(2.0)), Vec3::new(2.0, 0.0, 0.0));
        assert_eq!(vec(s.sample(3.9)), Vec3::new(2.0, 0.0, 0.0));
    }

    #[test]
    fn cubic_spline_follows_the_hermite_formula() {
        // Keys at 0 and 2 (td = 2): value 0 with out-tangent 1, value 4
        // with in-tangent 3. At u = 1/2 the basis is (1/2, 1/8, 1/2, -1/8):
        // 0 + 2 * 1/8 * 1 + 4 / 2 - 2 * 1/8 * 3 = 1.5.
        let c = channel(
            0,
            NodePath::Scale,
            NodeInterpolation::CubicSpline,
            &[0.0, 2.0],
            vecs(&[
                [9.0, 9.0, 9.0],
                [0.0, 1.0, 1.0],
                [1.0, 0.0, 0.0],
                [3.0, 0.0, 0.0],
                [4.0, 1.0, 1.0],
                [9.0, 9.0, 9.0],
            ]),
        );
        assert!(close(vec(c.sample(1.0)), Vec3::new(1.5, 1.0, 1.0)));
        // u = 1/4: basis (27/32, 9/64, 5/32, -3/64).
        let x = 2.0 * 9.0 / 64.0 + 4.0 * 5.0 / 32.0 - 2.0 * 3.0 / 64.0 * 3.0;
        assert!(close(vec(c.sample(0.5)), Vec3::new(x, 1.0, 1.0)));
        // The ends are the key values, never the tangents.
        assert_eq!(vec(c.sample(-1.0)), Vec3::new(0.0, 1.0, 1.0));
        assert_eq!(vec(c.sample(2.0)), Vec3::new(4.0, 1.0, 1.0));
    }

    #[test]
    fn rotations_take_the_short_way_and_stay_unit() {
        // -q90 is the same rotation as q90: the short way to it from the
        // identity passes 45 degrees, not 135.
        let q90 = Quat::from_rotation_y(FRAC_PI_2);
        let c = channel(
            0,
            NodePath::Rotation,
            NodeInterpolation::Linear,
            &[0.0, 1.0],
            vec![Value::Rotation(Quat::IDENTITY), Value::Rotation(-q90)],
        );
        let q = rot(c.sample(0.5));
        let (axis, angle) = q.to_axis_angle();
        assert!(
            (angle - FRAC_PI_4).abs() < 1e-5 && axis.y.abs() > 0.999,
            "{q}"
        );
        let v = q * Vec3::Z;
        assert!(
            close(v, Vec3::new(FRAC_PI_4.sin(), 0.0, FRAC_PI_4.cos())),
            "{v}"
        );
        // A cubic spline between the same keys with zero tangents eases but
        // comes out normalised.
        let c = channel(
            0,
            NodePath::Rotation,
            NodeInterpolation::CubicSpline,
            &[0.0, 1.0],
            vec![
                Value::Rotation(Quat::from_xyzw(0.0, 0.0, 0.0, 0.0)),
                Value::Rotation(Quat::IDENTITY),
                Value::Rotation(Quat::from_xyzw(0.0, 0.0, 0.0, 0.0)),
                Value::Rotation(Quat::from_xyzw(0.0, 0.0, 0.0, 0.0)),
                Value::Rotation(q90),
                Value::Rotation(Quat::from_xyzw(0.0, 0.0, 0.0, 0.0)),
            ],
        );
        let q = rot(c.sample(0.5));
        assert!((q.length() - 1.0).abs() < 1e-6);
        // Symmetric: halfway it is the normalised average, 45 degrees.
        assert!((q.angle_between(Quat::IDENTITY) - FRAC_PI_4).abs() < 1e-5);
    }
}

//! The built-in scenes' animations: `base` with an orbiting camera and a
//! light changing colour; `street` with a camera flying down the street,
//! cars driving, trees swaying and lamps blinking.

use lightmesh_core::animation::{Animation, Interpolation, Target, Track, Value};
use lightmesh_core::glam::{Quat, Vec3};
use lightmesh_core::scene::Scene;

fn track(name: &str, target: Target, interpolation: Interpolation, keys: &[(f32, Vec3)]) -> Track {
    Track {
        target,
        interpolation,
        times: keys.iter().map(|k| k.0).collect(),
        values: keys.iter().map(|k| Value::Vec(k.1)).collect(),
        name: name.to_string(),
    }
}

/// The built-in scenes that have an animation.
pub const ANIMATED: &[&str] = &["base", "street"];

/// The animation of built-in scene `name` (built as [`crate::builtin`]
/// builds it), if it has one.
pub fn builtin_animation(name: &str, scene: &Scene) -> Option<Animation> {
    match name {
        "base" => Some(base(scene)),
        "street" => Some(street(scene)),
        _ => None,
    }
}

/// 8 s: the camera circles the scene once at its height and distance,
/// looking at the same point; the first light goes from white to orange to
/// blue and back.
fn base(scene: &Scene) -> Animation {
    let c = &scene.camera;
    let center = c.look_at;
    let offset = c.position - center;
    let radius = Vec3::new(offset.x, 0.0, offset.z).length();
    let keys: Vec<(f32, Vec3)> = (0..=8)
        .map(|k| {
            let a = k as f32 / 8.0 * std::f32::consts::TAU;
            (
                k as f32,
                center + Vec3::new(radius * a.sin(), offset.y, radius * a.cos()),
            )
        })
        .collect();
    Animation {
        fps: 24.0,
        duration: 8.0,
        tracks: vec![
            track(
                "base.camera",
                Target::CameraPosition,
                Interpolation::Smooth,
                &keys,
            ),
            track(
                "base.light",
                Target::LightColor(0),
                Interpolation::Linear,
                &[
                    (0.0, scene.lights[0].color),
                    (2.5, Vec3::new(1.0, 0.55, 0.2)),
                    (5.5, Vec3::new(0.35, 0.5, 1.0)),
                    (8.0, scene.lights[0].color),
                ],
            ),
        ],
        nodes: None,
    }
}

/// Indices of the objects named `prefix` + anything.
fn named(scene: &Scene, f: impl Fn(&str) -> bool) -> Vec<usize> {
    (0..scene.objects.len())
        .filter(|&i| f(&scene.objects[i].name))
        .collect()
}

/// 6 s at 24 frames per second: the camera flies 50 m down the street at
/// walking-bird height; the six driving cars drive at 10 m/s in their
/// lanes; the twelve trees nearest the start sway their crowns by up to
/// 2 degrees; every eighth lamp blinks.
fn street(scene: &Scene) -> Animation {
    let duration = 6.0;
    let c = &scene.camera;
    let mut tracks = vec![
        track(
            "street.camera.position",
            Target::CameraPosition,
            Interpolation::Smooth,
            &[
                (0.0, c.position),
                (3.0, c.position + Vec3::new(-1.0, 1.0, -25.0)),
                (duration, c.position + Vec3::new(0.0, 0.5, -50.0)),
            ],
        ),
        track(
            "street.camera.look_at",
            Target::CameraLookAt,
            Interpolation::Smooth,
            &[
                (0.0, c.look_at),
                (duration, c.look_at + Vec3::new(0.0, -1.0, -50.0)),
            ],
        ),
    ];
    // The driving cars are the last six; each has a body, glass and wheels.
    let cars = named(scene, |n| n.starts_with("car_") && n.ends_with(".body"));
    for &body in cars.iter().rev().take(6) {
        let name = scene.objects[body]
            .name
            .trim_end_matches(".body")
            .to_string();
        let o = scene.objects[body].world_from_object;
        // Forward is the car's own -z (as the lanes are laid out).
        let forward = o.transform_vector3(Vec3::NEG_Z).normalize_or_zero();
        for part in named(scene, |n| n.starts_with(&format!("{name}."))) {
            tracks.push(track(
                &format!("street.{}", scene.objects[part].name),
                Target::ObjectTranslate(part),
                Interpolation::Linear,
                &[(0.0, Vec3::ZERO), (duration, forward * (10.0 * duration))],
            ));
        }
    }
    // Crowns sway about their base, the nearest twelve trees.
    let mut crowns = named(scene, |n| n.starts_with("tree_") && n.ends_with(".leaves"));
    crowns.sort_by(|&a, &b| {
        let z = |i: usize| -scene.objects[i].world_from_object.translation.z;
        z(a).total_cmp(&z(b))
    });
    for (k, &i) in crowns.iter().take(12).enumerate() {
        let phase = k as f32 * 0.7;
        let keys: Vec<f32> = (0..=12).map(|s| s as f32 * duration / 12.0).collect();
        tracks.push(Track {
            target: Target::ObjectRotate(i),
            interpolation: Interpolation::Smooth,
            times: keys.clone(),
            values: keys
                .iter()
                .map(|&t| {
                    let a = (2.0f32).to_radians() * (1.7 * t + phase).sin();
                    let b = (1.2f32).to_radians() * (1.1 * t + 2.0 * phase).cos();
                    Value::Rotation(Quat::from_rotation_x(a) * Quat::from_rotation_z(b))
                })
                .collect(),
            name: format!("street.{}", scene.objects[i].name),
        });
    }
    for i in (0..scene.lights.len()).step_by(8) {
        let on = scene.lights[i].intensity;
        let off = on * 0.05;
        tracks.push(track(
            &format!("street.lamp{i}"),
            Target::LightIntensity(i),
            Interpolation::Step,
            &[
                (0.0, Vec3::splat(on)),
                (1.0 + i as f32 * 0.02, Vec3::splat(off)),
                (1.4 + i as f32 * 0.02, Vec3::splat(on)),
                (3.5 + i as f32 * 0.01, Vec3::splat(off)),
                (3.8 + i as f32 * 0.01, Vec3::splat(on)),
            ],
        ));
    }
    Animation {
        fps: 24.0,
        duration,
        tracks,
        nodes: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn built_in_animations_validate_and_move_what_they_say() {
        for name in ["base", "street"] {
            let s = crate::builtin(name).unwrap();
            let a = builtin_animation(name, &s).unwrap();
            a.validate(&s).unwrap();
            let last = a.scene_at(&s, a.duration);
            last.validate().unwrap();
            assert_ne!(last.camera.position, s.camera.position, "{name}");
        }
        let s = crate::builtin("street").unwrap();
        let a = builtin_animation("street", &s).unwrap();
        assert_eq!(a.moving_objects().len(), 6 * 3 + 12);
        assert_eq!(a.frames(), 145);
        assert!(builtin_animation("many", &s).is_none());
        for (name, _) in crate::BUILTINS {
            let s = crate::builtin(name).unwrap();
            assert_eq!(
                builtin_animation(name, &s).is_some(),
                ANIMATED.contains(name),
                "{name}"
            );
        }
    }
}

//! The orbit camera: round trips with the renderer's camera, and each
//! control doing what a Blender user expects.

use lightmesh_core::camera::Camera;
use lightmesh_core::geometry::Aabb;
use lightmesh_core::glam::Vec3;
use lightmesh_view::{OrbitCamera, project};

fn base_camera() -> Camera {
    Camera {
        position: Vec3::new(0.0, 3.2, 9.5),
        look_at: Vec3::new(0.0, 0.9, 0.0),
        up: Vec3::Y,
        hfov_deg: 60.0,
        width: 640,
        height: 480,
    }
}

#[test]
fn from_camera_reproduces_position_and_look_at() {
    for c in [
        base_camera(),
        Camera {
            position: Vec3::new(-4.0, -1.0, 2.5),
            look_at: Vec3::new(1.0, 2.0, -3.0),
            ..base_camera()
        },
        Camera {
            position: Vec3::new(7.0, 0.5, -2.0),
            look_at: Vec3::new(0.0, 0.5, 0.0),
            ..base_camera()
        },
    ] {
        let o = OrbitCamera::from_camera(&c, 10.0).unwrap();
        let back = o.to_camera();
        assert!(
            (back.position - c.position).length() < 1e-4,
            "{back:?} vs {c:?}"
        );
        assert!((back.look_at - c.look_at).length() < 1e-4);
        assert_eq!((back.hfov_deg, back.width, back.height), (60.0, 640, 480));
        // And back again: the same orbit camera.
        let again = OrbitCamera::from_camera(&back, 10.0).unwrap();
        assert!((again.yaw_deg() - o.yaw_deg()).abs() < 1e-3);
        assert!((again.pitch_deg() - o.pitch_deg()).abs() < 1e-3);
    }
}

#[test]
fn degenerate_cameras_are_refused_not_panicked_on() {
    let mut c = base_camera();
    c.look_at = c.position;
    assert!(OrbitCamera::from_camera(&c, 1.0).is_err());
    c = base_camera();
    c.position.x = f32::NAN;
    assert!(OrbitCamera::from_camera(&c, 1.0).is_err());
    c = base_camera();
    c.hfov_deg = 180.0;
    assert!(OrbitCamera::from_camera(&c, 1.0).is_err());
}

#[test]
fn orbit_keeps_target_and_distance_and_clamps_pitch() {
    let mut o = OrbitCamera::from_camera(&base_camera(), 10.0).unwrap();
    let (t, d) = (o.target(), o.distance());
    o.orbit(100.0, 0.0);
    // Dragging right by 100 px turns the eye 40 degrees to the left.
    assert!((o.yaw_deg() - 320.0).abs() < 1e-3, "{}", o.yaw_deg());
    o.orbit(0.0, 1e6);
    assert!((o.pitch_deg() - lightmesh_view::camera::MAX_PITCH_DEG).abs() < 1e-3);
    o.orbit(0.0, -1e7);
    assert!((o.pitch_deg() + lightmesh_view::camera::MAX_PITCH_DEG).abs() < 1e-3);
    assert_eq!(o.target(), t);
    assert!(((o.eye() - o.target()).length() - d).abs() < 1e-4);
    // The camera stays renderable at the poles' edge.
    let f = o.to_camera().frame();
    assert!(f.r.is_finite() && f.u.is_finite());
    o.orbit(f32::NAN, f32::INFINITY);
    assert!(o.eye().is_finite());
}

#[test]
fn pan_moves_the_point_at_target_depth_with_the_mouse() {
    let mut o = OrbitCamera::from_camera(&base_camera(), 10.0).unwrap();
    o.orbit(37.0, -12.0);
    let target = o.target();
    let before = project(&o.to_camera(), target).unwrap();
    o.pan(25.0, -14.0);
    let after = project(&o.to_camera(), target).unwrap();
    assert!(
        (after.0 - before.0 - 25.0).abs() < 1e-2,
        "{before:?} -> {after:?}"
    );
    assert!(
        (after.1 - before.1 + 14.0).abs() < 1e-2,
        "{before:?} -> {after:?}"
    );
}

#[test]
fn zoom_is_multiplicative_and_never_passes_the_target() {
    let mut o = OrbitCamera::from_camera(&base_camera(), 10.0).unwrap();
    let d = o.distance();
    o.zoom(1.0);
    assert!((o.distance() - d / 1.2).abs() < 1e-4);
    o.zoom(-1.0);
    assert!((o.distance() - d).abs() < 1e-4);
    o.zoom(1e4);
    assert!(o.distance() > 0.0 && (o.eye() - o.target()).length() > 0.0);
    let c = o.to_camera();
    assert!(c.position != c.look_at);
}

#[test]
fn fly_moves_eye_and_target_together_at_scene_speed() {
    let mut o = OrbitCamera::from_camera(&base_camera(), 10.0).unwrap();
    let (eye, target) = (o.eye(), o.target());
    let f = o.to_camera().frame().f;
    o.fly(1.0, 0.0, 0.0, 2.0);
    // 0.5 scene sizes per second for 2 s: 10 units forward.
    assert!((o.target() - target - f * 10.0).length() < 1e-3);
    assert!((o.eye() - eye - f * 10.0).length() < 1e-3);
    o.fly(0.0, 0.0, 1.0, 0.1);
    assert!((o.target().y - (target + f * 10.0).y - 0.5).abs() < 1e-3);
}

#[test]
fn frame_shows_the_whole_sphere() {
    for (w, h) in [(640, 480), (300, 900)] {
        let mut o = OrbitCamera::from_camera(&base_camera(), 10.0).unwrap();
        o.set_viewport(w, h).unwrap();
        o.orbit(55.0, 20.0);
        let (center, radius) = (Vec3::new(1.0, 2.0, -3.0), 2.5);
        o.frame(center, radius).unwrap();
        let cam = o.to_camera();
        assert_eq!(cam.look_at, center);
        // Points of the sphere's silhouette along the image axes are inside
        // the image, and one pair touches its edges.
        let fr = cam.frame();
        let mut touches = false;
        for k in 0..64 {
            let a = k as f32 / 64.0 * std::f32::consts::TAU;
            for dir in [
                fr.r * a.cos() + fr.u * a.sin(),
                fr.f * a.cos() + fr.r * a.sin(),
                fr.f * a.cos() + fr.u * a.sin(),
            ] {
                let (x, y) = project(&cam, center + dir * radius).unwrap();
                assert!((-1e-2..=w as f32 + 1e-2).contains(&x), "{x}");
                assert!((-1e-2..=h as f32 + 1e-2).contains(&y), "{y}");
                touches |= x < 1.0 || y < 1.0;
            }
        }
        assert!(touches, "the sphere should fill the narrower side");
    }
    let mut o = OrbitCamera::from_camera(&base_camera(), 10.0).unwrap();
    assert!(o.frame(Vec3::ZERO, 0.0).is_err());
    assert!(o.frame_all(Aabb::EMPTY).is_err());
    o.frame_all(Aabb::new(Vec3::splat(-1.0), Vec3::splat(1.0)))
        .unwrap();
    assert_eq!(o.target(), Vec3::ZERO);
    assert!((o.scene_size() - 2.0 * 3f32.sqrt()).abs() < 1e-5);
}

//! Picking and dragging: projection and the renderer's rays are inverses,
//! dragged points stay under the cursor, and only visible markers are picked.

use lightmesh_core::camera::Camera;
use lightmesh_core::glam::Vec3;
use lightmesh_core::scene::Light;
use lightmesh_view::{drag_in_view_plane, pick_light, primary_ray, project};

fn camera() -> Camera {
    Camera {
        position: Vec3::new(1.0, 3.2, 9.5),
        look_at: Vec3::new(0.0, 0.9, 0.0),
        up: Vec3::Y,
        hfov_deg: 60.0,
        width: 640,
        height: 480,
    }
}

#[test]
fn primary_ray_is_the_renderers_ray() {
    let c = camera();
    let fr = c.frame();
    for (i, j) in [(0, 0), (319, 240), (639, 479), (17, 401)] {
        let mine = primary_ray(&c, i as f32 + 0.5, j as f32 + 0.5).unwrap();
        let theirs = fr.ray(i, j, 0.5, 0.5);
        assert!((mine.d - theirs.d).length() < 1e-6);
        assert_eq!(mine.o, theirs.o);
    }
}

#[test]
fn a_projected_point_picked_back_is_that_point() {
    let c = camera();
    for p in [
        Vec3::new(4.0, 7.0, 5.0),
        Vec3::new(-2.4, 0.7, 1.3),
        Vec3::new(30.0, -2.0, -40.0),
    ] {
        let (x, y) = project(&c, p).unwrap();
        let ray = primary_ray(&c, x, y).unwrap();
        let t = (p - ray.o).dot(ray.d);
        assert!(
            (ray.at(t) - p).length() < 1e-4 * (p - c.position).length(),
            "{p}"
        );
    }
    // And the other way: a pixel's ray, projected, gives the pixel.
    let ray = primary_ray(&c, 100.25, 300.75).unwrap();
    let (x, y) = project(&c, ray.at(5.0)).unwrap();
    assert!((x - 100.25).abs() < 1e-3 && (y - 300.75).abs() < 1e-3);
}

#[test]
fn points_behind_the_camera_have_no_pixel() {
    let c = camera();
    let behind = c.position + (c.position - c.look_at);
    assert_eq!(project(&c, behind), None);
    assert_eq!(project(&c, c.position), None);
}

#[test]
fn pick_light_takes_the_nearest_marker_and_never_one_behind() {
    let c = camera();
    let fr = c.frame();
    let near = c.position + fr.f * 3.0;
    let far = c.position + fr.f * 8.0;
    let behind = c.position - fr.f * 3.0;
    let lights = vec![
        Light::point(far, Vec3::ONE, 1.0),
        Light::point(behind, Vec3::ONE, 1.0),
        Light::point(near, Vec3::ONE, 1.0),
        Light::point(c.position + fr.f * 5.0 + fr.r * 2.0, Vec3::ONE, 1.0),
    ];
    let (x, y) = project(&c, near).unwrap();
    assert_eq!(pick_light(&c, &lights, x, y, 6.0), Some(2));
    assert_eq!(pick_light(&c, &lights[..2], x + 3.0, y, 6.0), Some(0));
    let (x4, y4) = project(&c, lights[3].position).unwrap();
    assert_eq!(pick_light(&c, &lights, x4 + 5.0, y4, 6.0), Some(3));
    assert_eq!(pick_light(&c, &lights, x4 + 7.0, y4, 6.0), None);
    // The light behind projects through the image centre if mirrored; it is
    // never picked, wherever the click.
    for (px, py) in [(320.0, 240.0), (x, y), (0.0, 0.0)] {
        assert_ne!(pick_light(&c, &lights[1..2], px, py, 1e4), Some(0));
    }
    assert_eq!(pick_light(&c, &lights, f32::NAN, y, 6.0), None);
}

#[test]
fn a_dragged_light_projects_to_the_cursor() {
    let c = camera();
    let start = Vec3::new(4.0, 7.0, 5.0);
    let from = project(&c, start).unwrap();
    for to in [(10.0, 20.0), (600.5, 470.25), (-50.0, 240.0)] {
        let moved = drag_in_view_plane(&c, start, from, to).unwrap();
        let (x, y) = project(&c, moved).unwrap();
        assert!(
            (x - to.0).abs() < 1e-3 && (y - to.1).abs() < 1e-3,
            "{to:?}: {x}, {y}"
        );
        // It stays in the plane through the start parallel to the image.
        let f = c.frame().f;
        assert!(((moved - start).dot(f)).abs() < 1e-4);
    }
    // Grabbed off centre, the grab point follows the cursor.
    let grab = (from.0 + 4.0, from.1 - 3.0);
    let moved = drag_in_view_plane(&c, start, grab, (200.0, 100.0)).unwrap();
    let (x, y) = project(&c, moved).unwrap();
    assert!((x - 196.0).abs() < 1e-2 && (y - 103.0).abs() < 1e-2);
    let behind = c.position - c.frame().f;
    assert_eq!(drag_in_view_plane(&c, behind, from, (0.0, 0.0)), None);
}

//! The oracle: every primitive of every object tested, no structure.

use super::{Accelerator, Hit, Placement};
use crate::geometry::Ray;
use crate::scene::{Scene, Shape};
use crate::shape::{RayShear, intersect_triangle};

/// Tests every primitive of every object: the oracle that the BVH is checked against.
pub struct BruteForce<'a> {
    /// The scene whose every primitive is tested.
    pub scene: &'a Scene,
}

impl BruteForce<'_> {
    fn each_hit(&self, ray: &Ray, t_max: f32, mut f: impl FnMut(u32, u32, f32, f32, f32) -> f32) {
        let mut t_max = t_max;
        for (i, o) in self.scene.objects.iter().enumerate() {
            let r = Placement::new(o.world_from_object).object_ray(ray);
            match &o.shape {
                Shape::Sphere(s) => {
                    if let Some(t) = s.intersect(&r, t_max) {
                        t_max = f(i as u32, 0, t, 0.0, 0.0);
                    }
                }
                Shape::Mesh(m) => {
                    let sh = RayShear::new(r.d);
                    for p in 0..m.indices.len() as u32 {
                        if let Some(h) = intersect_triangle(&r, &sh, m.triangle(p), t_max) {
                            t_max = f(i as u32, p, h.t, h.b1, h.b2);
                        }
                    }
                }
            }
        }
    }
}

impl Accelerator for BruteForce<'_> {
    fn intersect(&self, ray: &Ray, t_max: f32) -> Option<Hit> {
        let mut best = None;
        self.each_hit(ray, t_max, |instance, prim, t, b1, b2| {
            best = Some(Hit {
                t,
                instance,
                prim,
                b1,
                b2,
            });
            t
        });
        best
    }

    fn placement(&self, object: u32) -> Placement {
        Placement::new(self.scene.objects[object as usize].world_from_object)
    }

    fn occluded(&self, ray: &Ray, t_max: f32) -> bool {
        let mut any = false;
        self.each_hit(ray, t_max, |_, _, t, _, _| {
            any = true;
            t.min(0.0) // nothing nearer than 0 can follow: stop accepting hits
        });
        any
    }
}

//! Shadow hints (the shadow cache): tried first, they never change an answer.

use super::*;

/// Shadow segments to one light from points along a line, as neighbouring
/// pixels or light points trace them: the hint left by a blocked segment
/// names its blocker, is tried first by the next, and never changes an
/// answer, also when it comes from another structure (a rebuilt scene).
#[test]
fn shadow_hints_follow_the_blocker_and_never_change_an_answer() {
    let mut rng = Rng::new(41);
    let scene = instanced_scene(&mut rng);
    let accel = SceneAccel::build(&scene);
    let other = SceneAccel::build(&instanced_scene(&mut Rng::new(42)));
    let light = Vec3::new(0.5, 9.0, 0.3);
    let (mut blocked, mut kept) = (0, 0);
    for accel_for_hints in [&accel, &other] {
        let mut hint = ShadowHint::default();
        for k in 0..4000 {
            let f = k as f32 / 4000.0;
            let p = Vec3::new(
                -6.0 + 12.0 * f,
                -5.0 + (k % 7) as f32 * 0.01,
                0.2 * (f * 40.0).sin(),
            );
            let v = light - p;
            let ray = Ray::new(p, v.normalize());
            // Warm the hint on one structure, answer on the other.
            let mut warmed = hint;
            accel_for_hints.occluded_hinted(&ray, v.length(), &mut warmed);
            let before = hint;
            let got = accel.occluded_hinted(&ray, v.length(), &mut hint);
            assert_eq!(got, accel.occluded(&ray, v.length()), "segment {k}");
            assert_eq!(
                got,
                BruteForce { scene: &scene }.occluded(&ray, v.length()),
                "segment {k}"
            );
            if got {
                blocked += 1;
                kept += (hint.blocker() == before.blocker()) as u32;
                assert!(
                    hint.blocker().is_some(),
                    "a blocked segment names its blocker"
                );
            }
            let mut again = warmed;
            assert_eq!(
                accel.occluded_hinted(&ray, v.length(), &mut again),
                got,
                "segment {k}, foreign hint"
            );
        }
    }
    // Most blocked segments were blocked by what blocked the one before.
    assert!(blocked > 1000 && kept * 2 > blocked, "{kept} of {blocked}");
}

/// A hint aimed at every top-level item in turn, on the rays where box
/// tests are most fragile: a direction component of exactly 0 (a reciprocal
/// of infinity, so `0 * inf = NaN` for an origin on a face) or tiny, origins
/// on box faces, aimed just past box edges, near the origin and far from it.
/// Whatever the hint names, the answer is the plain one. (A review's fuzzing
/// of this kind found 9 wrong hinted answers in 1.5e8 queries with zero
/// components, before hints were limited to rays with finite, non-zero
/// reciprocals; this test is 150 times smaller and checks the property
/// broadly rather than that rare case.)
#[test]
fn hints_aimed_at_every_item_never_change_an_answer_on_axis_parallel_rays() {
    let mut rng = Rng::new(7);
    let (mut queries, mut blocked) = (0u64, 0u64);
    for round in 0..12 {
        let scene = edge_scene(&mut rng, round);
        let accel = SceneAccel::build(&scene);
        let boxes: Vec<Aabb> = accel
            .instances
            .iter()
            .flat_map(|i| i.top_entries().into_iter().map(|(_, b)| b))
            .collect();
        for _ in 0..400 {
            let (ray, t_maxes) = edge_ray(&mut rng, &boxes);
            for t_max in t_maxes {
                let want = accel.occluded(&ray, t_max);
                blocked += want as u64;
                for item in 0..boxes.len() as u32 {
                    let mut hint = ShadowHint::naming(item);
                    queries += 1;
                    assert_eq!(
                        accel.occluded_hinted(&ray, t_max, &mut hint),
                        want,
                        "round {round}, item {item}, t_max {t_max}; {}",
                        describe(&ray)
                    );
                }
            }
        }
    }
    assert!(
        blocked > 500 && queries > 1_000_000,
        "{blocked} blocked, {queries} queries"
    );
}

//! `[light_mesh]` and its regions: every bad value refused with the file, the place and the
//! key.

use super::*;

/// `[light_mesh]` and its regions: every bad value is refused naming the
/// file, the line and column of the value, and the key.
#[test]
fn bad_light_mesh_values() {
    // The scene's own lines are 1-5; `[light_mesh]` is line 6.
    let mesh = |rest: &str| toml_with(&format!("[light_mesh]\n{rest}"));
    // Lines 6-9; a region's keys after these start on line 10.
    let table = "[[light_mesh.regions]]\nname = \"table\"\nmin = [-1, 0, -1]\nmax = [1, 1.5, 1]\n";
    let region = |rest: &str| toml_with(&format!("{table}{rest}"));
    let cases: &[(String, &str)] = &[
        // Steps, factors and widths: positive, finite, within f32.
        (
            mesh("step = -1\n"),
            "7:8: light_mesh.step: the mesh step h must be a positive finite number, not -1",
        ),
        (
            mesh("step = 0\n"),
            "7:8: light_mesh.step: the mesh step h must be a positive finite number, not 0",
        ),
        (
            mesh("step = nan\n"),
            "7:8: light_mesh.step: NaN is not a finite number",
        ),
        (
            mesh("step = -inf\n"),
            "7:8: light_mesh.step: -inf is not a finite number",
        ),
        (mesh("step = 1e999\n"), "7:8: light_mesh.step: "),
        (
            mesh("step = 1e300\n"),
            "7:8: light_mesh.step: 1e300 is out of range",
        ),
        (
            mesh("step = \"fine\"\n"),
            "7:8: light_mesh.step: invalid type: string \"fine\", expected f64",
        ),
        (
            mesh("k = 0\n"),
            "7:5: light_mesh.k: the interpolation factor kI must be a positive finite number, not 0",
        ),
        (
            mesh("k = 17\n"),
            "7:5: light_mesh.k: kI = 17 is above the largest, 16",
        ),
        (
            mesh("penumbra = -0.2\n"),
            "7:12: light_mesh.penumbra: the penumbra width must be a positive finite number, not -0.2",
        ),
        // Both a step and a penumbra: the error is at the penumbra.
        (
            mesh("step = 0.05\nk = 2\npenumbra = 0.2\n"),
            "9:12: light_mesh.penumbra: give the mesh step or the penumbra width, not both",
        ),
        // Unknown keys.
        (
            mesh("stp = 0.05\n"),
            "7:1: light_mesh: unknown field `stp`, expected one of `step`, `k`, `penumbra`, `bounds`, `regions`",
        ),
        (
            mesh("[[light_mesh.region]]\nmin = [0, 0, 0]\n"),
            "7:14: light_mesh.region[0]: unknown field `region`, expected one of",
        ),
        (
            toml_with("[light_mesh.regions]\nmin = [0, 0, 0]\n"),
            "6:1: light_mesh.regions: invalid type: map, expected an array",
        ),
        // The outer box.
        (
            mesh("bounds = { min = [1, 0, 0], max = [0, 1, 1] }\n"),
            "7:10: light_mesh.bounds: box [1, 0, 0] .. [0, 1, 1] is empty (min above max)",
        ),
        (
            mesh("bounds = {\n  min = [0, 0, 0],\n  max = [1, -1, 1],\n}\n"),
            "7:10: light_mesh.bounds: box [0, 0, 0] .. [1, -1, 1] is empty (min above max)",
        ),
        (
            mesh("bounds = { min = [nan, 0, 0], max = [0, 1, 1] }\n"),
            "7:18: light_mesh.bounds.min: [NaN, 0, 0] is not finite",
        ),
        (
            mesh("bounds = { min = [0, 0, 0], max = [1, 1e39, 1] }\n"),
            "7:35: light_mesh.bounds.max: [1, 1e39, 1] is out of range",
        ),
        (
            mesh("bounds = { min = [0, 0, 0] }\n"),
            "7:10: light_mesh.bounds: missing field `max`",
        ),
        (
            mesh("bounds = { min = [0, 0], max = [1, 1, 1] }\n"),
            "7:18: light_mesh.bounds.min: invalid length 2, expected an array of length 3",
        ),
        (
            mesh("bounds = { min = [0, 0, 0], mx = [1, 1, 1] }\n"),
            "7:29: light_mesh.bounds: unknown field `mx`, expected `min` or `max`",
        ),
        (
            mesh("[light_mesh.bounds]\nmin = [0, 0, 0]\nmax = [1, 1, \"x\"]\n"),
            "9:14: light_mesh.bounds.max: invalid type: string \"x\", expected f64",
        ),
        // Regions, named by index and name.
        (
            region("step = -1\n"),
            "10:8: light_mesh.regions[0] (\"table\").step: the mesh step h must be a positive finite number, not -1",
        ),
        (
            region("step = nan\n"),
            "10:8: light_mesh.regions[0] (\"table\").step: NaN is not a finite number",
        ),
        (
            region("penumbra = 0\n"),
            "10:12: light_mesh.regions[0] (\"table\").penumbra: the penumbra width must be a positive finite number, not 0",
        ),
        (
            region("step = 0.02\npenumbra = 0.1\n"),
            "11:12: light_mesh.regions[0] (\"table\").penumbra: give the mesh step or the penumbra width, not both",
        ),
        (
            region("[[light_mesh.regions]]\nmin = [0, 0, 0]\nmax = [1, 1, 1]\nk = 20\n"),
            "13:5: light_mesh.regions[1] (\"region_1\").k: kI = 20 is above the largest, 16",
        ),
        (
            toml_with(&table.replace("max = [1, 1.5, 1]", "max = [1, -1.5, 1]")),
            "8:7: light_mesh.regions[0] (\"table\"): box [-1, 0, -1] .. [1, -1.5, 1] is empty (min above max)",
        ),
        (
            toml_with(&table.replace("min = [-1, 0, -1]", "min = [-inf, 0, -1]")),
            "8:7: light_mesh.regions[0] (\"table\").min: [-inf, 0, -1] is not finite",
        ),
        (
            toml_with(&table.replace("max = [1, 1.5, 1]\n", "")),
            "6:1: light_mesh.regions[0]: missing field `max`",
        ),
        (
            region("bounds = { min = [0, 0, 0], max = [1, 1, 1] }\n"),
            "10:1: light_mesh.regions[0]: unknown field `bounds`, expected one of `name`, `min`, `max`, `step`, `k`, `penumbra`",
        ),
        (
            region(
                "[[light_mesh.regions]]\nmin = [0, 0, 0]\nmax = [1, 1, 1]\nstep = 0.1\nkI = 2\n",
            ),
            "14:1: light_mesh.regions[1]: unknown field `kI`",
        ),
    ];
    for (text, expect) in cases {
        let e = toml_err(text);
        check(&e, &format!("scenes/bad.toml:{expect}"), &[]);
        assert!(e.location().is_some(), "{e:?}");
    }
    // A good file is accepted with each of these keys.
    parse_toml(&mesh("step = 0.05\nk = 2\n"), "ok.toml").unwrap();
    parse_toml(&region("penumbra = 0.1\nk = 3\n"), "ok.toml").unwrap();
}

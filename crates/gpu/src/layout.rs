//! The data the shaders read, as `#[repr(C)]` Pod structs: each is the twin of
//! the WGSL struct of the same name in `shaders/common.wgsl`, and a test
//! (`tests/it/shaders.rs`) checks every member's offset and size against naga's
//! layout of the WGSL. Vectors are `[f32; 4]` / `[u32; 4]` so that no member
//! needs padding.

use bytemuck::{Pod, Zeroable};

/// The frame: the camera's `CameraFrame`, the image and the mesh's sizes.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct Frame {
    /// Camera position; w: the G-buffer's near plane.
    pub cam_origin: [f32; 4],
    /// `f` with w = `t`; `r` with w = `tv`; `u`.
    pub cam_f: [f32; 4],
    pub cam_r: [f32; 4],
    pub cam_u: [f32; 4],
    pub background: [f32; 4],
    /// Width, height, lights, mask words.
    pub size: [u32; 4],
    /// Levels, brick capacity, fallback capacity, mode (0 LMM1, 1 shadow maps only).
    pub mesh: [u32; 4],
    /// Cube-map resolution, lights per batch, shading points per pixel, step 3 (LMM).
    pub cube: [u32; 4],
    /// The reference method: on, the sample grid's columns and rows.
    pub reference: [u32; 4],
    /// Masks carried from the last frame: bricks kept, swept boxes, 0, 0.
    pub carry: [u32; 4],
}

/// One scene object: its placement as rows of 3x4 matrices.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct Object {
    pub world_from_object: [[f32; 4]; 3],
    pub object_from_world: [[f32; 4]; 3],
    /// Rows of the inverse transpose of the linear part.
    pub normal_from_object: [[f32; 4]; 3],
    /// A sphere's centre and radius in object space.
    pub sphere: [f32; 4],
    /// Kind (0 mesh, 1 sphere), material, identity placement, 0.
    pub info: [u32; 4],
}

/// A Whitted material; `tex`: first texel, width, height, flags.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct Material {
    /// Albedo, ks.
    pub albedo: [f32; 4],
    /// Phong exponent n, kr.
    pub params: [f32; 4],
    pub tex: [u32; 4],
}

/// Texture flags of [`Material::tex`]`[3]`.
pub const TEX_ON: u32 = 1;
pub const TEX_WRAP_U_SHIFT: u32 = 1;
pub const TEX_WRAP_V_SHIFT: u32 = 3;
pub const TEX_NEAREST: u32 = 32;

/// A light as `light_term` needs it.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct Light {
    /// Position (or minus the direction of a directional light), `pw`.
    pub origin: [f32; 4],
    /// Colour, intensity.
    pub color: [f32; 4],
    /// Spot direction, cone scale.
    pub spot: [f32; 4],
    /// Cone offset, `1 / range^2`, the sphere's radius.
    pub extra: [f32; 4],
    /// Kind: 0 point, 1 spot, 2 directional.
    pub info: [u32; 4],
}

/// One level of the light mesh.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct Level {
    /// Lattice point (0, 0, 0), step h.
    pub origin: [f32; 4],
    /// `1 / h`, radius `r`.
    pub params: [f32; 4],
    /// Lattice points per axis, first entry of the level's brick table.
    pub dims: [u32; 4],
    /// Bricks per axis.
    pub bricks: [u32; 4],
    pub bounds_min: [f32; 4],
    pub bounds_max: [f32; 4],
}

/// A view to rasterise: the camera, a light's cube face, or a directional
/// light's orthographic map.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct View {
    /// Eye, near.
    pub origin: [f32; 4],
    /// Forward, far.
    pub fwd: [f32; 4],
    /// Right, NDC x scale.
    pub right: [f32; 4],
    /// Up, NDC y scale.
    pub up: [f32; 4],
    /// Texel size factor, orthographic (1), shadow map (1), resolution.
    pub info: [f32; 4],
}

/// One batch of the mesh fill.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct Batch {
    /// First light, lights in the batch, mask word, first bit in the word.
    pub lights: [u32; 4],
}

/// A node of the scene's BVH (`bvh::Node`): bounds row `r`, child `c` at
/// `b[2 r + c / 4][c % 4]`; the child references as the CPU encodes them.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct BvhNode {
    pub b: [[f32; 4]; 12],
    pub child: [[u32; 4]; 2],
}

/// A block of eight triangles (`accel::TriBlock`): vertex `v`, axis `a`, lane
/// `l` at `p[2 (3 v + a) + l / 4][l % 4]`; `prim` is `u32::MAX` on unused lanes.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct TriBlock {
    pub p: [[f32; 4]; 18],
    pub prim: [[u32; 4]; 2],
}

/// Per instance: first node of its mesh's tree, first block, first triangle
/// of its mesh in the global index array, 0.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct BvhInstance {
    pub info: [u32; 4],
}

/// First node of the top level (`u32::MAX`: the single instance is the
/// scene), instances (0: nothing to hit), 0, 0.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct BvhInfo {
    pub info: [u32; 4],
}

const _: () = {
    assert!(size_of::<BvhNode>() == 224);
    assert!(size_of::<TriBlock>() == 320);
    assert!(size_of::<Frame>() == 160);
    assert!(size_of::<Object>() == 176);
    assert!(size_of::<Material>() == 48);
    assert!(size_of::<Light>() == 80);
    assert!(size_of::<Level>() == 96);
    assert!(size_of::<View>() == 80);
    assert!(size_of::<Batch>() == 16);
};

/// A layout struct's name, size and members (name, offset, size).
pub type StructLayout = (&'static str, usize, Vec<(&'static str, usize, usize)>);

/// Every layout struct, for the test that compares them with the WGSL.
pub fn layouts() -> Vec<StructLayout> {
    macro_rules! layout {
        ($t:ident { $($m:ident),* $(,)? }) => {
            (
                stringify!($t),
                size_of::<$t>(),
                vec![$((
                    stringify!($m),
                    std::mem::offset_of!($t, $m),
                    {
                        fn size<T>(_: fn(&$t) -> &T) -> usize { size_of::<T>() }
                        size(|s: &$t| &s.$m)
                    },
                )),*],
            )
        };
    }
    vec![
        layout!(Frame {
            cam_origin,
            cam_f,
            cam_r,
            cam_u,
            background,
            size,
            mesh,
            cube,
            reference,
            carry
        }),
        layout!(Object {
            world_from_object,
            object_from_world,
            normal_from_object,
            sphere,
            info
        }),
        layout!(Material {
            albedo,
            params,
            tex
        }),
        layout!(Light {
            origin,
            color,
            spot,
            extra,
            info
        }),
        layout!(Level {
            origin,
            params,
            dims,
            bricks,
            bounds_min,
            bounds_max
        }),
        layout!(View {
            origin,
            fwd,
            right,
            up,
            info
        }),
        layout!(Batch { lights }),
        layout!(BvhNode { b, child }),
        layout!(TriBlock { p, prim }),
        layout!(BvhInstance { info }),
        layout!(BvhInfo { info }),
    ]
}

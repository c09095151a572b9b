//! Reading the files a scene is made from, within bounds.
//!
//! Every file the loaders read (scene files, imported models, MTL libraries,
//! glTF buffers, images) comes through [`read_file`]: regular files only (a
//! FIFO, a device such as `/dev/zero` or a socket is refused before it is
//! opened), at most [`MAX_FILE_BYTES`] each, and never more than that even
//! where the size the file system reports is wrong.
//!
//! What a file *declares* rather than holds is charged to one [`Budget`] per
//! scene, shared by every file the scene imports:
//! - meshes: at most [`GEOMETRY_FACTOR`] times the bytes of the distinct files
//!   read, plus [`GEOMETRY_SLACK`] (a zero-filled sparse glTF accessor, or one
//!   accessor that many primitives share, cannot inflate a small file);
//! - textures: each distinct image (by content) is decoded once and shared by
//!   every texture, material and file naming it, and all of them together hold
//!   at most [`MAX_SCENE_TEXELS`] texels.
//!
//! So loading a scene holds a bounded multiple of its files' size plus the
//! texture budget, never an amount that a count in a file sets.

use std::cell::{Cell, RefCell};
use std::collections::{HashMap, HashSet};
use std::hash::{Hash, Hasher};
use std::io::Read;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use lightmesh_core::glam::Vec3;
use lightmesh_core::shape::TriangleMesh;

/// Largest file read into memory (4 GiB).
pub const MAX_FILE_BYTES: u64 = 1 << 32;

/// Meshes may hold this many times the bytes of the files read...
pub const GEOMETRY_FACTOR: u64 = 8;
/// ...plus this many bytes (256 MiB).
pub const GEOMETRY_SLACK: u64 = 1 << 28;

/// Most texels of all of a scene's distinct images together (2^27, 1.5 GiB
/// of linear colour).
pub const MAX_SCENE_TEXELS: u64 = 1 << 27;

/// Reads the whole of the regular file `path`, refusing anything else and
/// anything over [`MAX_FILE_BYTES`]. Errors keep their kind (`NotFound`
/// stays `NotFound`); the others carry a message for the caller to place
/// after the file's name.
pub fn read_file(path: &Path) -> std::io::Result<Vec<u8>> {
    let refuse = |m: String| std::io::Error::other(m);
    let check = |meta: &std::fs::Metadata| {
        if meta.is_dir() {
            return Err(refuse("is a folder, not a file".into()));
        }
        if !meta.is_file() {
            return Err(refuse(
                "is not a regular file (a pipe, device or socket): refused".into(),
            ));
        }
        if meta.len() > MAX_FILE_BYTES {
            return Err(refuse(format!(
                "{} bytes exceed the limit of {MAX_FILE_BYTES} bytes (4 GiB) for one file",
                meta.len()
            )));
        }
        Ok(())
    };
    // The path's metadata first, so that a FIFO is refused without the open
    // that would block; then the opened file's, in case the path changed.
    check(&std::fs::metadata(path)?)?;
    let mut file = std::fs::File::open(path)?;
    let meta = file.metadata()?;
    check(&meta)?;
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    (&mut file)
        .take(MAX_FILE_BYTES + 1)
        .read_to_end(&mut bytes)?;
    if bytes.len() as u64 > MAX_FILE_BYTES {
        return Err(refuse(format!(
            "grew past the limit of {MAX_FILE_BYTES} bytes (4 GiB) for one file while read"
        )));
    }
    Ok(bytes)
}

/// A decoded image: linear texels, row by row, shared by every texture that
/// names the same image content.
pub struct Decoded {
    pub width: u32,
    pub height: u32,
    pub texels: Arc<[Vec3]>,
}

/// An image's encoded bytes and what they decoded to.
type Seen = (Vec<u8>, Arc<Decoded>);

/// What one scene's loading has read and holds (see the module's rule).
pub struct Budget {
    /// The distinct files read (canonical paths) and their bytes in all.
    files: RefCell<HashSet<PathBuf>>,
    input: Cell<u64>,
    /// Bytes of meshes made.
    geometry: Cell<u64>,
    /// Decoded images by a hash of their encoded bytes (kept to tell
    /// colliding contents apart).
    images: RefCell<HashMap<u64, Vec<Seen>>>,
    texels: Cell<u64>,
    /// [`MAX_SCENE_TEXELS`] (smaller in tests).
    texel_limit: u64,
}

impl Default for Budget {
    fn default() -> Self {
        Self {
            files: Default::default(),
            input: Default::default(),
            geometry: Default::default(),
            images: Default::default(),
            texels: Default::default(),
            texel_limit: MAX_SCENE_TEXELS,
        }
    }
}

impl Budget {
    /// [`read_file`], counting the file's bytes once however often (and by
    /// whatever path) it is read.
    pub fn read(&self, path: &Path) -> std::io::Result<Vec<u8>> {
        let bytes = read_file(path)?;
        let key = std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf());
        if self.files.borrow_mut().insert(key) {
            self.count_input(bytes.len() as u64);
        }
        Ok(bytes)
    }

    /// A budget for a scene given in memory, `bytes` long (a buffer parsed
    /// rather than a file read).
    pub fn of_bytes(bytes: usize) -> Self {
        let b = Self::default();
        b.count_input(bytes as u64);
        b
    }

    /// Counts bytes given in memory (a file parsed from a buffer).
    pub fn count_input(&self, bytes: u64) {
        self.input.set(self.input.get().saturating_add(bytes));
    }

    /// The bytes meshes may hold in all now.
    pub fn geometry_limit(&self) -> u64 {
        self.input
            .get()
            .saturating_mul(GEOMETRY_FACTOR)
            .saturating_add(GEOMETRY_SLACK)
    }

    /// Charges the bytes `mesh` holds; the error says the limit.
    pub fn charge_mesh(&self, mesh: &TriangleMesh) -> Result<(), String> {
        let vec3 = std::mem::size_of::<Vec3>() as u64;
        let bytes = mesh.positions.len() as u64 * vec3
            + mesh.normals.as_ref().map_or(0, |n| n.len() as u64 * vec3)
            + mesh.uvs.as_ref().map_or(0, |u| u.len() as u64 * 8)
            + mesh.indices.len() as u64 * 12;
        self.charge_geometry(bytes)
    }

    /// Charges `bytes` of a new mesh; the error says the limit.
    pub fn charge_geometry(&self, bytes: u64) -> Result<(), String> {
        let total = self.geometry.get().saturating_add(bytes);
        let limit = self.geometry_limit();
        if total > limit {
            return Err(format!(
                "the meshes would hold {total} bytes, over the limit of {limit} ({GEOMETRY_FACTOR} times the {} bytes of the files read, plus {GEOMETRY_SLACK})",
                self.input.get()
            ));
        }
        self.geometry.set(total);
        Ok(())
    }

    /// The decoded image of `bytes` (PNG or JPEG of sRGB colour), decoded on
    /// its first use only, within the scene's texel budget.
    pub fn image(&self, bytes: &[u8]) -> Result<Arc<Decoded>, String> {
        let mut h = std::collections::hash_map::DefaultHasher::new();
        bytes.hash(&mut h);
        let key = h.finish();
        if let Some(same) = self.images.borrow().get(&key) {
            if let Some((_, d)) = same.iter().find(|(b, _)| b.as_slice() == bytes) {
                return Ok(d.clone());
            }
        }
        let left = self.texel_limit - self.texels.get();
        let (width, height, texels) =
            crate::texture::decode_srgb_within(bytes, left).map_err(|e| match e {
                crate::texture::DecodeError::OverBudget(n) => format!(
                    "{n} texels would make {} in the scene's images, over the limit of {} for all of them",
                    self.texels.get() + n,
                    self.texel_limit
                ),
                crate::texture::DecodeError::Other(m) => m,
            })?;
        self.texels.set(self.texels.get() + texels.len() as u64);
        let decoded = Arc::new(Decoded {
            width,
            height,
            texels: texels.into(),
        });
        self.images
            .borrow_mut()
            .entry(key)
            .or_default()
            .push((bytes.to_vec(), decoded.clone()));
        Ok(decoded)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refuses_what_is_not_a_regular_file() {
        let dir = std::env::temp_dir();
        let e = read_file(&dir).unwrap_err();
        assert!(e.to_string().contains("is a folder"), "{e}");
        #[cfg(unix)]
        {
            let e = read_file(Path::new("/dev/zero")).unwrap_err();
            assert!(e.to_string().contains("not a regular file"), "{e}");
        }
        let e = read_file(&dir.join("lightmesh-no-such-file")).unwrap_err();
        assert_eq!(e.kind(), std::io::ErrorKind::NotFound);
    }

    fn png(w: u32, h: u32, grey: u8) -> Vec<u8> {
        let img = image::GrayImage::from_pixel(w, h, image::Luma([grey]));
        let mut out = Vec::new();
        img.write_to(&mut std::io::Cursor::new(&mut out), image::ImageFormat::Png)
            .unwrap();
        out
    }

    #[test]
    fn an_image_is_decoded_once_and_all_count_against_one_limit() {
        let b = Budget {
            texel_limit: 100,
            ..Budget::default()
        };
        let a = b.image(&png(8, 8, 10)).unwrap();
        // The same content again (another texture, material or file): shared.
        let again = b.image(&png(8, 8, 10)).unwrap();
        assert!(Arc::ptr_eq(&a.texels, &again.texels));
        assert_eq!(b.texels.get(), 64);
        // Other content is decoded, within what is left.
        let e = b.image(&png(8, 8, 200)).err().unwrap();
        assert!(
            e.contains("64 texels would make 128") && e.contains("limit of 100"),
            "{e}"
        );
        let small = b.image(&png(6, 6, 200)).unwrap();
        assert_eq!((small.width, small.height, b.texels.get()), (6, 6, 100));
    }

    #[test]
    fn a_file_read_twice_counts_once() {
        let path = std::env::temp_dir().join(format!("lightmesh-budget-{}", std::process::id()));
        std::fs::write(&path, [7u8; 100]).unwrap();
        let b = Budget::default();
        b.read(&path).unwrap();
        b.read(
            &path
                .parent()
                .unwrap()
                .join(".")
                .join(path.file_name().unwrap()),
        )
        .unwrap();
        std::fs::remove_file(&path).unwrap();
        assert_eq!(b.input.get(), 100);
        assert_eq!(b.geometry_limit(), 800 + GEOMETRY_SLACK);
        assert!(b.charge_geometry(GEOMETRY_SLACK).is_ok());
        assert!(b.charge_geometry(800).is_ok());
        let e = b.charge_geometry(1).unwrap_err();
        assert!(e.contains("over the limit"), "{e}");
    }
}

//! The rendered image and its PNG encoding.

use solidtex_mesh::atomic_file::{Prepared, prepare_atomically};
use std::io::Write;
use std::path::Path;

use crate::PreviewError;

/// An RGBA8 image (sRGB, straight alpha), rows top to bottom.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Image {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width × height × 4` bytes: R, G, B, A per pixel, row-major from the top-left corner.
    pub rgba: Vec<u8>,
}

impl Image {
    /// The RGBA value of pixel `(x, y)` (`y = 0` is the top row).
    pub fn pixel(&self, x: u32, y: u32) -> [u8; 4] {
        let k = (y as usize * self.width as usize + x as usize) * 4;
        [
            self.rgba[k],
            self.rgba[k + 1],
            self.rgba[k + 2],
            self.rgba[k + 3],
        ]
    }

    /// Encodes the image as PNG into `out`.
    pub fn encode_png(&self, out: impl Write) -> Result<(), png::EncodingError> {
        let mut encoder = png::Encoder::new(out, self.width, self.height);
        encoder.set_color(png::ColorType::Rgba);
        encoder.set_depth(png::BitDepth::Eight);
        encoder.set_compression(png::Compression::Fast);
        let mut writer = encoder.write_header()?;
        writer.write_image_data(&self.rgba)?;
        writer.finish()
    }
}

/// Writes `image` as a PNG file, atomically: it is encoded into a temporary file next to `path`
/// which is then renamed over `path`, so a failed write never leaves a truncated image.
pub fn write_png(path: &Path, image: &Image) -> Result<(), PreviewError> {
    prepare_png(path, image)?
        .commit()
        .map_err(|error| PreviewError::Io {
            path: path.to_owned(),
            error,
        })
}

/// The first phase of [`write_png`], for a picture written together with other outputs: the
/// complete PNG is written and synced beside `path`, which changes only at the commit
/// ([`solidtex_mesh::atomic_file::commit_all`]); dropping the handle deletes the temporary.
pub fn prepare_png(path: &Path, image: &Image) -> Result<Prepared, PreviewError> {
    let io_err = |error: std::io::Error| PreviewError::Io {
        path: path.to_owned(),
        error,
    };
    prepare_atomically(path, ".png.tmp", io_err, |out| {
        image.encode_png(out).map_err(|error| PreviewError::Encode {
            path: path.to_owned(),
            error,
        })
    })
}

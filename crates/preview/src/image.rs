//! The rendered image and its PNG encoding.

use std::io::{BufWriter, Write};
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
    let io_err = |error: std::io::Error| PreviewError::Io {
        path: path.to_owned(),
        error,
    };
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let tmp = tempfile::Builder::new()
        .prefix(".solidtex-preview")
        .suffix(".png.tmp")
        .tempfile_in(dir)
        // Without tempfile's own "at path <temporary name>": the message names `path` already.
        .map_err(|e| io_err(std::io::Error::new(e.kind(), e.kind().to_string())))?;
    let mut out = BufWriter::new(tmp.as_file());
    image
        .encode_png(&mut out)
        .map_err(|error| PreviewError::Encode {
            path: path.to_owned(),
            error,
        })?;
    out.flush().map_err(io_err)?;
    drop(out);
    let permissions = final_permissions(path, tmp.as_file()).map_err(io_err)?;
    tmp.as_file().set_permissions(permissions).map_err(io_err)?;
    tmp.persist(path).map_err(|e| io_err(e.error))?;
    Ok(())
}

/// Permissions of the finished file: those of the file it replaces, else 0644 on Unix (the
/// temporary file is created 0600, which is not what a user expects of an output).
fn final_permissions(path: &Path, tmp: &std::fs::File) -> std::io::Result<std::fs::Permissions> {
    if let Ok(existing) = std::fs::metadata(path) {
        return Ok(existing.permissions());
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let _ = tmp;
        Ok(std::fs::Permissions::from_mode(0o644))
    }
    #[cfg(not(unix))]
    {
        Ok(tmp.metadata()?.permissions())
    }
}

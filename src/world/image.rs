//! Decoding map images (PNG, PGM) into 8-bit grey, the way map_server reads them.

use std::io::Cursor;

/// Largest image accepted, in pixels (a guard against absurd headers, not a real limit: the
/// biggest map in use has 5.25 M pixels).
pub const MAX_IMAGE_PIXELS: u64 = 1 << 28;

/// The most a deflate stream expands, rounded up: 1032:1 (zlib's technical details, on the
/// maximum compression factor).
const DEFLATE_MAX_EXPANSION: usize = 1040;

/// An 8-bit grey image, row-major with the **top** row first (image order, not grid order).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GreyImage {
    pub width: u32,
    pub height: u32,
    /// `width · height` grey values; pixel `(col, row)` is at `row · width + col`, row 0 on top.
    pub pixels: Vec<u8>,
}

impl GreyImage {
    /// The grey value at column `col`, row `row` (row 0 on top), or `None` outside.
    pub fn get(&self, col: u32, row: u32) -> Option<u8> {
        if col < self.width && row < self.height {
            self.pixels.get(row as usize * self.width as usize + col as usize).copied()
        } else {
            None
        }
    }
}

/// Why an image could not be decoded.
#[derive(Debug, thiserror::Error)]
pub enum ImageError {
    #[error("not a PNG or PGM image (unrecognised leading bytes {0:02x?})")]
    UnknownFormat(Vec<u8>),
    #[error("invalid PNG: {0}")]
    Png(String),
    #[error("invalid PGM: {0}")]
    Pgm(String),
    #[error("image has zero size ({width} x {height} pixels)")]
    ZeroSize { width: u32, height: u32 },
    #[error("image too large ({width} x {height} pixels, at most {MAX_IMAGE_PIXELS} accepted)")]
    TooLarge { width: u32, height: u32 },
    #[error("unsupported PNG pixel layout {0}")]
    UnsupportedLayout(String),
}

/// Decodes a PNG or PGM (P5 binary 8/16-bit, P2 ASCII) from memory. The format is detected from
/// the magic bytes. Colour pixels become the mean of R, G, B (truncated, as map_server does);
/// alpha is ignored; 16-bit samples keep their high byte (PNG) or are rescaled by `maxval` (PGM).
pub fn decode_image(bytes: &[u8]) -> Result<GreyImage, ImageError> {
    if bytes.starts_with(b"\x89PNG\r\n\x1a\n") {
        decode_png(bytes)
    } else if bytes.starts_with(b"P5") || bytes.starts_with(b"P2") {
        decode_pgm(bytes)
    } else {
        Err(ImageError::UnknownFormat(bytes.iter().take(8).copied().collect()))
    }
}

fn check_size(width: u32, height: u32) -> Result<usize, ImageError> {
    if width == 0 || height == 0 {
        return Err(ImageError::ZeroSize { width, height });
    }
    let n = u64::from(width) * u64::from(height);
    if n > MAX_IMAGE_PIXELS {
        return Err(ImageError::TooLarge { width, height });
    }
    Ok(n as usize)
}

fn decode_png(bytes: &[u8]) -> Result<GreyImage, ImageError> {
    let png_err = |e: png::DecodingError| ImageError::Png(e.to_string());
    let mut decoder = png::Decoder::new(Cursor::new(bytes));
    decoder.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
    let mut reader = decoder.read_info().map_err(png_err)?;
    let (width, height) = reader.info().size();
    let n = check_size(width, height)?;
    let size =
        reader.output_buffer_size().ok_or_else(|| ImageError::Png("output buffer size overflows".into()))?;
    // The raw rows (a filter byte and the packed samples each) are one deflate stream inside the
    // file, so a header that claims more than the file could inflate to is refused before the
    // buffer is allocated. The buffer then holds at most 32 bytes per raw byte (1-bit palette
    // samples expanded to RGBA).
    let raw = reader.info().raw_bytes();
    if raw > bytes.len().saturating_mul(DEFLATE_MAX_EXPANSION) {
        return Err(ImageError::Png(format!(
            "{width} x {height} pixels need {raw} bytes of image data, more than the file's {} \
             bytes can inflate to (deflate expands at most {DEFLATE_MAX_EXPANSION}:1)",
            bytes.len()
        )));
    }
    let mut buf = vec![0u8; size];
    let frame = reader.next_frame(&mut buf).map_err(png_err)?;
    if frame.bit_depth != png::BitDepth::Eight {
        return Err(ImageError::UnsupportedLayout(format!("{:?}", frame.bit_depth)));
    }
    let channels = match frame.color_type {
        png::ColorType::Grayscale => 1,
        png::ColorType::GrayscaleAlpha => 2,
        png::ColorType::Rgb => 3,
        png::ColorType::Rgba => 4,
        other => return Err(ImageError::UnsupportedLayout(format!("{other:?}"))),
    };
    let line = frame.line_size;
    if line < width as usize * channels || buf.len() < line * height as usize {
        return Err(ImageError::Png("decoded frame smaller than the image".into()));
    }
    let mut pixels = Vec::with_capacity(n);
    for row in buf.chunks_exact(line).take(height as usize) {
        let row = &row[..width as usize * channels];
        match channels {
            1 => pixels.extend_from_slice(row),
            2 => pixels.extend(row.chunks_exact(2).map(|p| p[0])),
            _ => pixels.extend(
                row.chunks_exact(channels)
                    .map(|p| ((u16::from(p[0]) + u16::from(p[1]) + u16::from(p[2])) / 3) as u8),
            ),
        }
    }
    Ok(GreyImage { width, height, pixels })
}

/// Cursor over a PGM header: whitespace-separated tokens, `#` comments to the end of a line.
struct PgmTokens<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl<'a> PgmTokens<'a> {
    fn skip_space_and_comments(&mut self) {
        while let Some(&b) = self.bytes.get(self.pos) {
            if b == b'#' {
                while self.bytes.get(self.pos).is_some_and(|&c| c != b'\n' && c != b'\r') {
                    self.pos += 1;
                }
            } else if b.is_ascii_whitespace() {
                self.pos += 1;
            } else {
                break;
            }
        }
    }

    fn number(&mut self, what: &str) -> Result<u32, ImageError> {
        self.skip_space_and_comments();
        let start = self.pos;
        while self.bytes.get(self.pos).is_some_and(u8::is_ascii_digit) {
            self.pos += 1;
        }
        let digits = &self.bytes[start..self.pos];
        if digits.is_empty() {
            return Err(ImageError::Pgm(if self.pos >= self.bytes.len() {
                format!("truncated: missing {what}")
            } else {
                format!("expected a number for {what}")
            }));
        }
        std::str::from_utf8(digits)
            .ok()
            .and_then(|s| s.parse::<u32>().ok())
            .ok_or_else(|| ImageError::Pgm(format!("{what} out of range")))
    }
}

fn decode_pgm(bytes: &[u8]) -> Result<GreyImage, ImageError> {
    let ascii = bytes[1] == b'2';
    let mut t = PgmTokens { bytes, pos: 2 };
    let width = t.number("width")?;
    let height = t.number("height")?;
    let maxval = t.number("maxval")?;
    if maxval == 0 || maxval > 65535 {
        return Err(ImageError::Pgm(format!("maxval must be in 1..=65535, got {maxval}")));
    }
    let n = check_size(width, height)?;
    let scale = |v: u32| -> Result<u8, ImageError> {
        if v > maxval {
            return Err(ImageError::Pgm(format!("sample {v} exceeds maxval {maxval}")));
        }
        Ok(((v * 255 + maxval / 2) / maxval) as u8)
    };
    if ascii {
        // Every sample but the last needs a digit and a separator, so the rest of the file
        // bounds what to reserve, whatever the header claims.
        let mut pixels = Vec::with_capacity(n.min((bytes.len() - t.pos).div_ceil(2)));
        for _ in 0..n {
            pixels.push(scale(t.number("pixel data")?)?);
        }
        Ok(GreyImage { width, height, pixels })
    } else {
        // Exactly one whitespace byte separates maxval from the raster.
        if !t.bytes.get(t.pos).is_some_and(u8::is_ascii_whitespace) {
            return Err(ImageError::Pgm("missing whitespace after maxval".into()));
        }
        let data = &bytes[t.pos + 1..];
        let sample_bytes = if maxval > 255 { 2 } else { 1 };
        if data.len() < n * sample_bytes {
            return Err(ImageError::Pgm(format!(
                "truncated: {} bytes of pixel data, {} needed",
                data.len(),
                n * sample_bytes
            )));
        }
        let mut pixels = Vec::with_capacity(n);
        if sample_bytes == 1 {
            for &b in &data[..n] {
                pixels.push(scale(u32::from(b))?);
            }
        } else {
            for s in data[..2 * n].chunks_exact(2) {
                pixels.push(scale(u32::from(u16::from_be_bytes([s[0], s[1]])))?);
            }
        }
        Ok(GreyImage { width, height, pixels })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn encode_png(w: u32, h: u32, ct: png::ColorType, bd: png::BitDepth, data: &[u8]) -> Vec<u8> {
        encode_png_with(w, h, ct, bd, data, None)
    }

    fn encode_png_with(
        w: u32,
        h: u32,
        ct: png::ColorType,
        bd: png::BitDepth,
        data: &[u8],
        palette: Option<Vec<u8>>,
    ) -> Vec<u8> {
        let mut out = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut out, w, h);
            enc.set_color(ct);
            enc.set_depth(bd);
            if let Some(p) = palette {
                enc.set_palette(p);
            }
            let mut wr = enc.write_header().unwrap();
            wr.write_image_data(data).unwrap();
        }
        out
    }

    #[test]
    fn png_colour_types_become_grey() {
        use png::{BitDepth as B, ColorType as C};
        let g = decode_image(&encode_png(2, 1, C::Grayscale, B::Eight, &[0, 200])).unwrap();
        assert_eq!((g.width, g.height, g.pixels), (2, 1, vec![0, 200]));
        let g = decode_image(&encode_png(2, 1, C::GrayscaleAlpha, B::Eight, &[10, 0, 250, 9]));
        assert_eq!(g.unwrap().pixels, vec![10, 250]);
        let g = decode_image(&encode_png(1, 1, C::Rgb, B::Eight, &[30, 60, 91])).unwrap();
        assert_eq!(g.pixels, vec![60]);
        let g = decode_image(&encode_png(1, 1, C::Rgba, B::Eight, &[255, 255, 254, 0])).unwrap();
        assert_eq!(g.pixels, vec![254]);
        let g = decode_image(&encode_png(2, 1, C::Grayscale, B::Sixteen, &[0x12, 0x34, 0xff, 1]));
        assert_eq!(g.unwrap().pixels, vec![0x12, 0xff]);
        // 1-bit grey: 0b10 -> white, black.
        let g = decode_image(&encode_png(2, 1, C::Grayscale, B::One, &[0b1000_0000])).unwrap();
        assert_eq!(g.pixels, vec![255, 0]);
        let pal = vec![0, 0, 0, 255, 255, 255, 90, 90, 93];
        let bytes = encode_png_with(3, 1, C::Indexed, B::Eight, &[2, 1, 0], Some(pal));
        assert_eq!(decode_image(&bytes).unwrap().pixels, vec![91, 255, 0]);
    }

    #[test]
    fn pgm_variants() {
        let g = decode_image(b"P5\n# made by hand\n3 2\n255\n\x00\x01\x02\x03\x04\xff").unwrap();
        assert_eq!((g.width, g.height), (3, 2));
        assert_eq!(g.pixels, vec![0, 1, 2, 3, 4, 255]);
        assert_eq!(g.get(2, 1), Some(255));
        assert_eq!(g.get(3, 0), None);
        let g = decode_image(b"P2 2 2 # c\n 15\n0 15\n#x\n 7 8").unwrap();
        assert_eq!(g.pixels, vec![0, 255, 119, 136]);
        let g = decode_image(b"P5 2 1 65535\n\xff\xff\x80\x00").unwrap();
        assert_eq!(g.pixels, vec![255, 128]);
    }

    #[test]
    fn broken_images_are_errors_not_panics() {
        // Incompressible data, so that the image data fills most of the file.
        let mut state = 0x2545_f491_4f6c_dd1d_u64;
        let data: Vec<u8> = (0..64 * 64)
            .map(|_| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                (state >> 32) as u8
            })
            .collect();
        let good = encode_png(64, 64, png::ColorType::Grayscale, png::BitDepth::Eight, &data);
        assert!(good.len() > 3000);
        for cut in [8, 20, 33, 100, good.len() / 2, good.len() - 200] {
            assert!(decode_image(&good[..cut]).is_err(), "cut at {cut}");
        }
        assert!(matches!(decode_image(b"hello world"), Err(ImageError::UnknownFormat(_))));
        assert!(matches!(decode_image(b""), Err(ImageError::UnknownFormat(_))));
        for bad in [
            &b"P5"[..],
            b"P5 3",
            b"P5 3 2 255\n\x00\x01",
            b"P5 0 2 255\n",
            b"P5 3 2 0\n",
            b"P5 3 2 255",
            b"P2 2 1 10\n3 11",
            b"P2 2 1 10\n3",
            b"P5 99999999999 1 255\n",
            b"P5 100000 100000 255\n",
            b"P2 a b",
        ] {
            assert!(decode_image(bad).is_err(), "{:?}", String::from_utf8_lossy(bad));
        }
        let mut garbage = good.clone();
        for b in garbage.iter_mut().skip(40) {
            *b ^= 0x5a;
        }
        assert!(decode_image(&garbage).is_err());
    }
}

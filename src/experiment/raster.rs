//! Renders a [`Scene`] into pixels and PNG bytes: the scene's own SVG ([`Scene::to_svg`])
//! rasterised by resvg, its text in the DejaVu Sans embedded in the binary
//! (`assets/fonts/`), so that every host draws the same pixels whatever fonts it has.

use super::chart::{Raster, Scene, Shape};
use resvg::{tiny_skia, usvg};
use std::collections::HashMap;
use std::sync::{Arc, OnceLock};

/// DejaVu Sans 2.37 (Bitstream Vera licence, `assets/fonts/LICENSE`).
static DEJAVU_SANS: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
/// The family every figure's text is drawn in (the SVG names it first).
const FONT_FAMILY: &str = "DejaVu Sans";

/// The embedded font, loaded once.
fn fonts() -> Arc<usvg::fontdb::Database> {
    static FONTS: OnceLock<Arc<usvg::fontdb::Database>> = OnceLock::new();
    FONTS
        .get_or_init(|| {
            let mut db = usvg::fontdb::Database::new();
            db.load_font_data(DEJAVU_SANS.to_vec());
            db.set_sans_serif_family(FONT_FAMILY);
            Arc::new(db)
        })
        .clone()
}

/// Why a figure could not be drawn.
#[derive(Debug, thiserror::Error)]
pub enum FigureError {
    #[error("a figure of {width} x {height} pixels cannot be drawn")]
    Size { width: u32, height: u32 },
    #[error("the figure's SVG does not parse: {0}")]
    Svg(#[from] usvg::Error),
    #[error("cannot encode the figure as PNG: {0}")]
    Png(#[from] png::EncodingError),
}

/// The scene's pixels, top row first, RGB. Its images are taken from the scene (by their
/// `href`), not from files.
pub fn rasterize(scene: &Scene) -> Result<Raster, FigureError> {
    let mut pixmap = tiny_skia::Pixmap::new(scene.width, scene.height)
        .ok_or(FigureError::Size { width: scene.width, height: scene.height })?;
    let mut images = HashMap::new();
    for shape in &scene.shapes {
        if let Shape::Image { href, raster, .. } = shape {
            images.insert(href.clone(), Arc::new(encode_png(raster)?));
        }
    }
    let options = usvg::Options {
        font_family: FONT_FAMILY.into(),
        fontdb: fonts(),
        // Only the scene's own images: no file is read.
        image_href_resolver: usvg::ImageHrefResolver {
            resolve_data: Box::new(|_, _, _| None),
            resolve_string: Box::new(move |href, _| {
                images.get(href).map(|png| usvg::ImageKind::PNG(png.clone()))
            }),
        },
        ..usvg::Options::default()
    };
    let tree = usvg::Tree::from_str(&scene.to_svg(), &options)?;
    resvg::render(&tree, tiny_skia::Transform::identity(), &mut pixmap.as_mut());
    // The SVG's white background makes every pixel opaque, so the premultiplied colour is the
    // colour.
    let rgb = pixmap.data().chunks_exact(4).flat_map(|p| [p[0], p[1], p[2]]).collect();
    Ok(Raster { width: scene.width, height: scene.height, rgb })
}

/// PNG bytes (8-bit RGB) of `raster`.
pub fn encode_png(raster: &Raster) -> Result<Vec<u8>, FigureError> {
    crate::output::MapImage { width: raster.width, height: raster.height, rgb: raster.rgb.clone() }
        .encode_png()
        .map_err(FigureError::from)
}

#[cfg(test)]
mod tests {
    use super::super::chart::{Anchor, Rgb};
    use super::*;

    fn px(r: &Raster, x: u32, y: u32) -> [u8; 3] {
        let i = ((y * r.width + x) * 3) as usize;
        [r.rgb[i], r.rgb[i + 1], r.rgb[i + 2]]
    }

    fn dark_pixels(r: &Raster, xs: std::ops::Range<u32>, ys: std::ops::Range<u32>) -> usize {
        ys.flat_map(|y| xs.clone().map(move |x| (x, y))).filter(|&(x, y)| px(r, x, y)[0] < 128).count()
    }

    #[test]
    fn draws_rects_lines_images_and_text_in_the_embedded_font() {
        let mut s = Scene::new(120, 60);
        s.rect(0.0, 0.0, 10.0, 10.0, Rgb::BLACK);
        // A 2 px line centred on the pixel boundary y = 20: rows 19 and 20 fully covered.
        s.line((0.0, 20.0), (119.0, 20.0), Rgb(255, 0, 0), 2.0);
        let map = Arc::new(Raster { width: 2, height: 1, rgb: vec![0, 0, 255, 0, 255, 0] });
        s.shapes.push(Shape::Image {
            x: 100.0,
            y: 0.0,
            w: 20.0,
            h: 10.0,
            href: "map.png".into(),
            raster: map,
        });
        s.text(20.0, 50.0, "Path 12.5 m", 12.0, Anchor::Start);
        let r = rasterize(&s).unwrap();
        assert_eq!((r.width, r.height, r.rgb.len()), (120, 60, 120 * 60 * 3));
        assert_eq!(px(&r, 5, 5), [0, 0, 0]);
        assert_eq!(px(&r, 5, 14), [255, 255, 255]);
        assert_eq!(px(&r, 60, 19), [255, 0, 0]);
        assert_eq!(px(&r, 60, 20), [255, 0, 0]);
        // The image, scaled up without smoothing: its left pixel blue, its right one green.
        assert_eq!(px(&r, 104, 5), [0, 0, 255]);
        assert_eq!(px(&r, 115, 5), [0, 255, 0]);
        // Text of size 12 on the baseline y = 50: ink between the cap height and the baseline
        // (and the descender), right of x = 20, none above it or left of it.
        assert!(dark_pixels(&r, 20..100, 38..54) > 40, "no text drawn");
        assert_eq!(dark_pixels(&r, 0..20, 30..60), 0);
        assert_eq!(dark_pixels(&r, 0..120, 24..36), 0);
        assert!(encode_png(&r).unwrap().starts_with(b"\x89PNG"));
    }

    #[test]
    fn vertical_text_reads_upwards_from_its_anchor() {
        let mut s = Scene::new(40, 100);
        s.shapes.push(Shape::Text {
            x: 20.0,
            y: 90.0,
            text: "coverage".into(),
            size: 12.0,
            anchor: Anchor::Start,
            color: Rgb::BLACK,
            vertical: true,
        });
        let r = rasterize(&s).unwrap();
        // Rotated by −90° about (20, 90): the text runs up from y = 90, its glyphs left of the
        // baseline x = 20 (only the descender of the g crosses it, by under 0.3 em).
        assert!(dark_pixels(&r, 6..21, 30..91) > 40);
        assert_eq!(dark_pixels(&r, 0..40, 91..100), 0);
        assert_eq!(dark_pixels(&r, 24..40, 0..100), 0);
    }

    #[test]
    fn an_empty_figure_is_an_error_not_a_panic() {
        assert!(rasterize(&Scene::new(0, 10)).unwrap_err().to_string().contains("0 x 10 pixels"));
    }
}

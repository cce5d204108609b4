//! Map YAML + image: a generated map loads to the cells map_server's rule gives, in every image
//! encoding; a broken field is refused naming the field; any mutation of the bytes gives a world
//! or an error, never a panic.

use super::runner;
use explore::grid::CellIndex;
use explore::world::{FreeRule, MapYamlError, World, WorldError, decode_image};
use proptest::collection::vec;
use proptest::prelude::*;

/// How the image is written.
#[derive(Debug, Clone, Copy)]
enum Encoding {
    PgmBinary,
    PgmBinary16,
    PgmAscii,
    PngGrey,
    PngGreyAlpha,
    PngRgb,
}

#[derive(Debug, Clone)]
struct MapCase {
    width: u32,
    height: u32,
    /// Image order: row 0 on top.
    pixels: Vec<u8>,
    /// Hundredths of a metre per pixel.
    resolution_cm: u32,
    /// Hundredths of a metre.
    origin_cm: (i32, i32),
    negate: bool,
    negate_as_bool: bool,
    /// Hundredths.
    free_thresh_pc: u32,
    occupied_thresh_pc: u32,
    mode: Option<&'static str>,
    encoding: Encoding,
}

impl MapCase {
    fn yaml(&self) -> String {
        let negate = match (self.negate_as_bool, self.negate) {
            (true, n) => n.to_string(),
            (false, n) => u8::from(n).to_string(),
        };
        let mut text = format!(
            "# generated\nimage: map.img\nresolution: {}\norigin: [{}, {}, 0.0]\nnegate: {negate}\n\
             occupied_thresh: {}\nfree_thresh: {}\n",
            f64::from(self.resolution_cm) / 100.0,
            f64::from(self.origin_cm.0) / 100.0,
            f64::from(self.origin_cm.1) / 100.0,
            f64::from(self.occupied_thresh_pc) / 100.0,
            f64::from(self.free_thresh_pc) / 100.0,
        );
        if let Some(mode) = self.mode {
            text.push_str(&format!("mode: {mode}\n"));
        }
        text
    }

    fn image(&self) -> Vec<u8> {
        let (w, h) = (self.width, self.height);
        match self.encoding {
            Encoding::PgmBinary => {
                let mut out = format!("P5\n# by hand\n{w} {h}\n255\n").into_bytes();
                out.extend_from_slice(&self.pixels);
                out
            }
            Encoding::PgmBinary16 => {
                let mut out = format!("P5 {w} {h} 65535\n").into_bytes();
                for &v in &self.pixels {
                    out.extend_from_slice(&(u16::from(v) * 257).to_be_bytes());
                }
                out
            }
            Encoding::PgmAscii => {
                let samples: Vec<String> = self.pixels.iter().map(u8::to_string).collect();
                format!("P2\n{w} {h}\n255\n{}\n", samples.join(" ")).into_bytes()
            }
            Encoding::PngGrey => png(w, h, png::ColorType::Grayscale, &self.pixels),
            Encoding::PngGreyAlpha => {
                let data: Vec<u8> = self.pixels.iter().flat_map(|&v| [v, 255 - v]).collect();
                png(w, h, png::ColorType::GrayscaleAlpha, &data)
            }
            Encoding::PngRgb => {
                let data: Vec<u8> = self.pixels.iter().flat_map(|&v| [v, v, v]).collect();
                png(w, h, png::ColorType::Rgb, &data)
            }
        }
    }

    /// map_server's trinary rule in exact integer arithmetic: p = (255 − v) / 255 (v / 255 with
    /// negate) is free iff p < free_thresh = k / 100, i.e. 100 (255 − v) < 255 k.
    fn free(&self, v: u8) -> bool {
        let darkness = if self.negate { u32::from(v) } else { 255 - u32::from(v) };
        100 * darkness < 255 * self.free_thresh_pc
    }
}

fn png(w: u32, h: u32, colour: png::ColorType, data: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    let mut encoder = png::Encoder::new(&mut out, w, h);
    encoder.set_color(colour);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header().expect("png header");
    writer.write_image_data(data).expect("png data");
    writer.finish().expect("png end");
    out
}

fn map_case() -> impl Strategy<Value = MapCase> {
    let encoding = prop_oneof![
        Just(Encoding::PgmBinary),
        Just(Encoding::PgmBinary16),
        Just(Encoding::PgmAscii),
        Just(Encoding::PngGrey),
        Just(Encoding::PngGreyAlpha),
        Just(Encoding::PngRgb),
    ];
    let mode = prop_oneof![Just(None), Just(Some("trinary")), Just(Some("scale"))];
    (1u32..=12, 1u32..=12, 1u32..=99)
        .prop_flat_map(move |(width, height, free_thresh_pc)| {
            // Pixels near the thresholds' boundaries as often as anywhere else.
            let pixels = vec(any::<u8>(), (width * height) as usize);
            (
                Just((width, height, free_thresh_pc)),
                pixels,
                free_thresh_pc + 1..=100,
                (1u32..=200, -10_000i32..10_000, -10_000i32..10_000),
                (any::<bool>(), any::<bool>()),
                mode.clone(),
                encoding.clone(),
            )
        })
        .prop_map(
            |(
                (width, height, free_thresh_pc),
                pixels,
                occupied_thresh_pc,
                (resolution_cm, ox, oy),
                (negate, negate_as_bool),
                mode,
                encoding,
            )| MapCase {
                width,
                height,
                pixels,
                resolution_cm,
                origin_cm: (ox, oy),
                negate,
                negate_as_bool,
                free_thresh_pc,
                occupied_thresh_pc,
                mode,
                encoding,
            },
        )
}

proptest! {
    #![proptest_config(runner(256))]

    #[test]
    fn a_generated_map_loads_to_the_cells_map_servers_rule_gives(case in map_case()) {
        let world = World::from_bytes("generated", &case.yaml(), &case.image(), FreeRule::MapServer)
            .unwrap_or_else(|e| panic!("{case:?}: {e}"));
        let g = world.geometry();
        prop_assert_eq!((g.width, g.height), (case.width, case.height));
        prop_assert_eq!(g.resolution_m, f64::from(case.resolution_cm) / 100.0);
        prop_assert_eq!(g.origin.x_m, f64::from(case.origin_cm.0) / 100.0);
        prop_assert_eq!(g.origin.y_m, f64::from(case.origin_cm.1) / 100.0);
        let mut free = 0;
        for row in 0..case.height {
            for col in 0..case.width {
                let v = case.pixels[(row * case.width + col) as usize];
                // Image row 0 is the top; grid row 0 the bottom.
                let cell = CellIndex { x: col as i32, y: (case.height - 1 - row) as i32 };
                prop_assert_eq!(world.is_free(cell), case.free(v), "pixel ({}, {}) = {}", col, row, v);
                prop_assert_eq!(world.is_free_point(g.center_of(cell)), case.free(v));
                free += usize::from(case.free(v));
            }
        }
        prop_assert_eq!(world.free_cell_count(), free);
        // Outside the image is an obstacle.
        let (left, above) = (CellIndex { x: -1, y: 0 }, CellIndex { x: 0, y: case.height as i32 });
        prop_assert!(!world.is_free(left) && !world.is_free(above));
    }

    #[test]
    fn the_grey_threshold_rule_ignores_the_yaml_thresholds(case in map_case(), threshold in any::<u8>()) {
        let world = World::from_bytes("generated", &case.yaml(), &case.image(), FreeRule::GreyAtLeast(threshold))
            .unwrap_or_else(|e| panic!("{case:?}: {e}"));
        let expected = case.pixels.iter().filter(|&&v| v >= threshold).count();
        prop_assert_eq!(world.free_cell_count(), expected);
    }

    #[test]
    fn a_broken_field_is_refused_naming_the_field(case in map_case(), broken in broken_field()) {
        let (field, line) = broken;
        let yaml: String = case
            .yaml()
            .lines()
            .map(|l| if l.starts_with(&format!("{field}:")) { line.clone() } else { l.to_string() })
            .chain((field == "mode" && case.mode.is_none()).then(|| line.clone()))
            .collect::<Vec<_>>()
            .join("\n");
        match World::from_bytes("generated", &yaml, &case.image(), FreeRule::MapServer) {
            Err(WorldError::MapYaml(MapYamlError::InvalidField { field: named, file, .. })) => {
                prop_assert_eq!(named, field, "{}", yaml);
                prop_assert!(file.contains("generated"));
            }
            other => prop_assert!(false, "{}: {:?}", yaml, other.map(|w| w.free_cell_count())),
        }
    }

    #[test]
    fn a_missing_or_unknown_key_is_refused_naming_the_key(case in map_case(), drop_key in 0usize..6, extra in "[a-z_]{3,12}") {
        let keys = ["image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh"];
        let yaml: String = case
            .yaml()
            .lines()
            .filter(|l| !l.starts_with(&format!("{}:", keys[drop_key])))
            .collect::<Vec<_>>()
            .join("\n");
        let error = World::from_bytes("generated", &yaml, &case.image(), FreeRule::MapServer)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        prop_assert!(error.contains(keys[drop_key]), "{}: {}", yaml, error);
        if !keys.contains(&extra.as_str()) && extra != "mode" {
            let yaml = format!("{}{extra}: 1\n", case.yaml());
            let error = World::from_bytes("generated", &yaml, &case.image(), FreeRule::MapServer)
                .err()
                .map(|e| e.to_string())
                .unwrap_or_default();
            prop_assert!(error.contains(&extra), "{}: {}", yaml, error);
        }
    }

    #[test]
    fn mutated_bytes_give_a_world_of_the_decoded_image_or_an_error(
        case in map_case(),
        edits in vec((any::<prop::sample::Index>(), any::<u8>(), 0u8..3), 1..4),
        in_yaml in any::<bool>(),
    ) {
        let mut yaml = case.yaml().into_bytes();
        let mut image = case.image();
        let target = if in_yaml { &mut yaml } else { &mut image };
        for (at, byte, how) in edits {
            let i = at.index(target.len() + 1);
            match how {
                0 if i < target.len() => target[i] ^= byte | 1,
                1 => target.truncate(i),
                _ => target.insert(i, byte),
            }
        }
        let yaml = String::from_utf8_lossy(&yaml);
        for rule in [FreeRule::MapServer, FreeRule::GreyAtLeast(250)] {
            match World::from_bytes("generated", &yaml, &image, rule) {
                Ok(world) => {
                    let decoded = decode_image(&image).expect("a world came from this image");
                    prop_assert_eq!(
                        (world.geometry().width, world.geometry().height),
                        (decoded.width, decoded.height)
                    );
                }
                Err(e) => prop_assert!(e.to_string().starts_with("generated"), "{}", e),
            }
        }
    }
}

/// A field and a line that gives it an unacceptable value.
fn broken_field() -> impl Strategy<Value = (&'static str, String)> {
    prop_oneof![
        Just(("resolution", "resolution: 0.0".to_string())),
        (1u32..1000).prop_map(|k| ("resolution", format!("resolution: -{}", f64::from(k) / 100.0))),
        Just(("resolution", "resolution: .nan".to_string())),
        Just(("resolution", "resolution: .inf".to_string())),
        Just(("origin", "origin: [1.0, 2.0]".to_string())),
        Just(("origin", "origin: [1.0, 2.0, 0.0, 4.0]".to_string())),
        (1u32..314).prop_map(|k| ("origin", format!("origin: [0.0, 0.0, {}]", f64::from(k) / 100.0))),
        Just(("origin", "origin: [.nan, 0.0, 0.0]".to_string())),
        (2i64..100).prop_map(|k| ("negate", format!("negate: {k}"))),
        Just(("negate", "negate: -1".to_string())),
        (101u32..1000)
            .prop_map(|k| ("occupied_thresh", format!("occupied_thresh: {}", f64::from(k) / 100.0))),
        (1u32..100).prop_map(|k| ("free_thresh", format!("free_thresh: -{}", f64::from(k) / 100.0))),
        Just(("free_thresh", "free_thresh: 1.0".to_string())),
        Just(("mode", "mode: raw".to_string())),
        "[a-z]{1,8}"
            .prop_filter("not a supported mode", |m| m != "trinary" && m != "scale")
            .prop_map(|m| ("mode", format!("mode: {m}"))),
        Just(("image", "image: \"  \"".to_string())),
    ]
}

//! A map_server YAML and its image, as a user hands them over: the bytes before the first NUL are
//! the YAML, the rest the image (PNG or PGM). Loading gives a world or an error value under both
//! free-cell rules; a panic or an abort is a finding.
#![no_main]

use explore::world::{FreeRule, World, decode_image};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let split = data.iter().position(|b| *b == 0).unwrap_or(data.len());
    let yaml = String::from_utf8_lossy(&data[..split]);
    let image = data.get(split + 1..).unwrap_or_default();
    let _ = decode_image(image);
    for rule in [FreeRule::MapServer, FreeRule::GreyAtLeast(250)] {
        if let Ok(world) = World::from_bytes("fuzz", &yaml, image, rule) {
            assert!(world.geometry().width > 0 && world.geometry().height > 0);
        }
    }
});

//! A tiny Foxglove WebSocket client for `explore run --foxglove` and `explore monitor`: connects to
//! ADDR (retrying until the server is up), subscribes to every channel the server advertises (as
//! it advertises them) and counts the
//! messages and bytes it gets per topic until the server closes (the trial ended) or SECONDS pass.
//!
//! ```sh
//! cargo run --release --example foxglove_client -- 127.0.0.1:8765 [SECONDS]
//! ```

#[path = "../tests/common/foxglove_client.rs"]
mod foxglove_client;

use foxglove_client::{Event, FoxgloveClient};
use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::time::{Duration, Instant};

fn main() -> Result<(), String> {
    let mut args = std::env::args().skip(1);
    let address: SocketAddr = args
        .next()
        .ok_or("usage: foxglove_client HOST:PORT [SECONDS]")?
        .parse()
        .map_err(|e| format!("HOST:PORT: {e}"))?;
    let seconds: f64 = args.next().map_or(Ok(600.0), |s| s.parse()).map_err(|e| format!("SECONDS: {e}"))?;
    let deadline = Instant::now() + Duration::from_secs_f64(seconds);
    let mut client = loop {
        match FoxgloveClient::connect(address, deadline) {
            Ok(c) => break c,
            Err(e) if Instant::now() < deadline && e.starts_with("connect") => {
                std::thread::sleep(Duration::from_millis(2));
            }
            Err(e) => return Err(e),
        }
    };
    let t0 = Instant::now();
    // The server advertises its channels right after serverInfo.
    while client.channels.is_empty() {
        match client.next(deadline)? {
            Some(Event::Closed) | None => return Err("no channel advertised".into()),
            _ => {}
        }
    }
    client.subscribe_new()?;
    let mut counts: BTreeMap<String, (u64, u64)> = BTreeMap::new();
    let mut last_time = 0;
    loop {
        match client.next(deadline)? {
            Some(Event::Data(m)) => {
                let topic = client.subscribed.get(&m.subscription).cloned().unwrap_or_default();
                let c = counts.entry(topic).or_default();
                c.0 += 1;
                c.1 += m.payload.len() as u64;
                last_time = last_time.max(m.log_time_ns);
            }
            // Channels come and go (`explore monitor`): subscribe to the new ones.
            Some(Event::Json(_)) => {
                client.subscribe_new()?;
            }
            Some(Event::Closed) | None => break,
        }
    }
    let names = client.subscribed.len();
    println!("subscribed to {names} topics for {:.2} s", t0.elapsed().as_secs_f64());
    for (topic, (n, bytes)) in &counts {
        println!("{topic:<50} {n:>8} messages {bytes:>12} bytes");
    }
    println!("last log time {:.1} s of sim time", last_time as f64 * 1e-9);
    Ok(())
}

//! `explore bench`: the kernel benchmarks on a world's grid, as a table or as JSON.

use anyhow::{Result, bail};
use clap::Args;
use explore::bench::run_kernels;

use crate::load_world;

#[derive(Args)]
pub struct BenchArgs {
    /// World whose grid the kernels run on [default: cave]
    #[arg(long, default_value = "cave")]
    pub world: String,
    /// Print one JSON object instead of a table
    #[arg(long)]
    pub json: bool,
    /// Runs per kernel; the median is reported
    #[arg(long, default_value_t = 15)]
    pub repeats: usize,
}

pub fn bench(args: BenchArgs) -> Result<()> {
    if args.repeats == 0 {
        bail!("--repeats must be at least 1");
    }
    let (world, start) = load_world(&args.world, None)?;
    let r = run_kernels(&world, start, args.repeats)?;
    if args.json {
        say!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        say!(
            "world {} ({} x {} cells at {} m, {} cells)",
            r.world,
            r.width,
            r.height,
            r.resolution_m,
            r.cells
        );
        say!("distance transform       {:>10.2} ns/cell", r.edt_ns_per_cell);
        say!(
            "reachability (Dijkstra)  {:>10.2} ns/cell ({:.2} ns per reached cell, {} reached)",
            r.reachability_ns_per_cell,
            r.reachability_ns_per_reached_cell,
            r.reachable_cells
        );
        say!(
            "frontier extraction      {:>10.2} ns/cell ({} frontier cells)",
            r.frontiers_ns_per_cell,
            r.frontier_cells
        );
        say!("re-check (goal still a frontier?) {:>6.2} ns per check", r.recheck_ns_per_check);
        say!("ray casting (grid)       {:>10.3} M rays/s", r.raycast_rays_per_s / 1e6);
        say!("ray casting (parry2d)    {:>10.3} M rays/s", r.raycast_parry_rays_per_s / 1e6);
        say!("scan integration         {:>10.2} us per 181-beam scan", r.scan_integration_us);
        say!("scan payload seal        {:>10.2} us (bincode + HMAC-SHA256 tag)", r.scan_seal_us);
        say!("scan payload check       {:>10.2} us (tag + decode)", r.scan_verify_decode_us);
    }
    Ok(())
}

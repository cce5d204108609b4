//! `explore bench`: the kernel benchmarks on a world's grid, or the scaling benchmark
//! (`--scaling`), as a table or as JSON.

use anyhow::{Result, bail};
use clap::Args;
use explore::bench::{
    SCALING_BLOCKS_DEFAULT, SCALING_TICKS_DEFAULT, office_blocks, run_kernels, run_scaling,
};
use std::sync::Arc;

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
    /// Instead of the kernels, whole exploration ticks (closest-rr, true pose) against the world's
    /// size: synthetic office floors of 10^5 to 10^7 free cells, then each --world given
    #[arg(long)]
    pub scaling: bool,
    /// --scaling: ticks per world
    #[arg(long, default_value_t = SCALING_TICKS_DEFAULT)]
    pub ticks: u64,
    /// --scaling: office floors of N x N blocks of 10 m, comma-separated [default: 2,3,5,8,11,16]
    #[arg(long, value_delimiter = ',')]
    pub blocks: Option<Vec<u32>>,
    /// --scaling: worlds to run after the office floors (built-in names, gen:KIND:SEED, map YAMLs)
    #[arg(long = "also", value_delimiter = ',')]
    pub also: Vec<String>,
}

fn scaling(args: &BenchArgs) -> Result<()> {
    if args.ticks == 0 {
        bail!("--ticks must be at least 1");
    }
    let blocks = args.blocks.clone().unwrap_or_else(|| SCALING_BLOCKS_DEFAULT.to_vec());
    if let Some(bad) = blocks.iter().find(|&&n| n == 0 || n > 40) {
        bail!("--blocks: {bad} is not between 1 and 40 blocks per side");
    }
    let mut worlds = Vec::new();
    for &n in &blocks {
        let (world, start) = office_blocks(n);
        worlds.push((Arc::new(world), start));
    }
    for name in &args.also {
        worlds.push(load_world(name, None)?);
    }
    let points = run_scaling(&worlds, args.ticks)?;
    if args.json {
        say!("{}", serde_json::to_string_pretty(&points)?);
        return Ok(());
    }
    say!(
        "{:<22} {:>10} {:>10} {:>6} {:>10} {:>12} {:>12} {:>12} {:>9} {:>10}",
        "world",
        "free cells",
        "grid cells",
        "plans",
        "us/tick",
        "explorer us",
        "ms per plan",
        "plan p99 ms",
        "x real",
        "peak MiB"
    );
    for p in &points {
        say!(
            "{:<22} {:>10} {:>10} {:>6} {:>10.1} {:>12.1} {:>12.3} {:>12.3} {:>9.0} {:>10.1}",
            p.world,
            p.free_cells,
            p.grid_cells,
            p.plans,
            p.us_per_tick,
            p.explorer_us_per_tick,
            p.explorer_ms_per_plan,
            p.plan_ms_p99,
            p.times_real_time,
            p.peak_rss_kib as f64 / 1024.0
        );
    }
    Ok(())
}

pub fn bench(args: BenchArgs) -> Result<()> {
    if args.scaling {
        return scaling(&args);
    }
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

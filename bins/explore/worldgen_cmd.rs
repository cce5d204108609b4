//! `explore worldgen`: write a generated floor plan as a map_server map.

use anyhow::{Context, Result};
use clap::Args;
use explore::world::floorplan::{FloorPlanKind, generate, write_map_server};
use std::path::PathBuf;

#[derive(Args)]
pub struct WorldgenArgs {
    /// Floor plan kind: office, corridor, loop, aliasing, clutter or hall
    #[arg(long)]
    pub kind: String,
    /// Seed: the same kind and seed always give the same map
    #[arg(long)]
    pub seed: u64,
    /// Output directory (created if missing); the map is written as DIR/gen-KIND-SEED.yaml and
    /// DIR/gen-KIND-SEED.pgm
    #[arg(long)]
    pub out: PathBuf,
}

pub fn worldgen(args: WorldgenArgs) -> Result<()> {
    let kind: FloorPlanKind = args.kind.parse().context("--kind")?;
    let plan = generate(kind, args.seed).with_context(|| format!("--kind {kind} --seed {}", args.seed))?;
    let (yaml, pgm) = write_map_server(&plan.world, &args.out, &plan.name)
        .with_context(|| format!("--out {}", args.out.display()))?;
    let g = plan.world.geometry();
    say!("world            {}", plan.name);
    say!(
        "size             {} x {} cells at {} m ({:.1} x {:.1} m), {:.0} m² free, {} rooms",
        g.width,
        g.height,
        g.resolution_m,
        f64::from(g.width) * g.resolution_m,
        f64::from(g.height) * g.resolution_m,
        plan.world.free_area_m2(),
        plan.room_count
    );
    say!(
        "start            {:.2},{:.2},{:.0} (what `--world gen:{kind}:{}` starts from)",
        plan.start.x_m,
        plan.start.y_m,
        plan.start.theta_rad.to_degrees(),
        args.seed
    );
    say!("wrote            {}", yaml.display());
    say!("wrote            {}", pgm.display());
    Ok(())
}

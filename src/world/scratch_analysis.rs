use super::*;
use std::path::Path;

fn components(w: usize, h: usize, ok: &[bool]) -> Vec<u32> {
    let mut label = vec![0u32; w * h];
    let mut next = 0;
    let mut stack = Vec::new();
    for s in 0..w * h {
        if !ok[s] || label[s] != 0 {
            continue;
        }
        next += 1;
        label[s] = next;
        stack.push(s);
        while let Some(i) = stack.pop() {
            let (x, y) = (i % w, i / w);
            let mut n = |j: usize| {
                if ok[j] && label[j] == 0 {
                    label[j] = next;
                    stack.push(j);
                }
            };
            if x > 0 {
                n(i - 1)
            }
            if x + 1 < w {
                n(i + 1)
            }
            if y > 0 {
                n(i - w)
            }
            if y + 1 < h {
                n(i + w)
            }
        }
    }
    label
}

fn robot_ok(world: &World, r: f64) -> Vec<bool> {
    let g = world.geometry();
    let (w, h) = (g.width as i32, g.height as i32);
    let k = (r / g.resolution_m).ceil() as i32 + 1;
    let mut ok = vec![false; g.len()];
    for y in 0..h {
        for x in 0..w {
            let c = crate::grid::CellIndex::new(x, y);
            if !world.is_free(c) {
                continue;
            }
            let mut good = true;
            'o: for dy in -k..=k {
                for dx in -k..=k {
                    let d = c.offset(dx, dy);
                    // distance from centre to nearest point of the obstacle cell square
                    let ex = ((dx.abs() as f64) - 0.5).max(0.0) * g.resolution_m;
                    let ey = ((dy.abs() as f64) - 0.5).max(0.0) * g.resolution_m;
                    if !world.is_free(d) && ex.hypot(ey) < r {
                        good = false;
                        break 'o;
                    }
                }
            }
            ok[(y * w + x) as usize] = good;
        }
    }
    ok
}

fn save(world: &World, label: &[u32], ok: &[bool], biggest: u32, path: &str) {
    let g = world.geometry();
    let (w, h) = (g.width as usize, g.height as usize);
    let mut data = vec![0u8; w * h * 3];
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            let o = ((h - 1 - y) * w + x) * 3;
            let px = if !world.free_mask()[i] {
                [0, 0, 0]
            } else if !ok[i] {
                [180, 180, 180]
            } else if label[i] == biggest {
                [255, 255, 255]
            } else {
                [255, 0, 0]
            };
            data[o..o + 3].copy_from_slice(&px);
        }
    }
    let f = std::fs::File::create(path).unwrap();
    let mut e = png::Encoder::new(std::io::BufWriter::new(f), w as u32, h as u32);
    e.set_color(png::ColorType::Rgb);
    e.set_depth(png::BitDepth::Eight);
    e.write_header().unwrap().write_image_data(&data).unwrap();
}

#[test]
fn analyse_maps() {
    for m in [
        "uos_avz5floor_gazebo",
        "uos_avz5floor_open",
        "uos_avz5floor_closed",
        "uos_avz5floor_plan",
        "stage_cave",
        "stage_hospital_section_40x18m",
    ] {
        let world =
            World::load(Path::new(&format!("/work/shared/maps/{m}.yaml")), FreeRule::MapServer).unwrap();
        let g = *world.geometry();
        let a = g.resolution_m * g.resolution_m;
        let stage =
            World::load(Path::new(&format!("/work/shared/maps/{m}.yaml")), FreeRule::GreyAtLeast(128))
                .unwrap();
        let free_lab = components(g.width as usize, g.height as usize, world.free_mask());
        let mut sizes = std::collections::HashMap::<u32, usize>::new();
        for &l in &free_lab {
            if l > 0 {
                *sizes.entry(l).or_default() += 1;
            }
        }
        let mut sv: Vec<usize> = sizes.values().copied().collect();
        sv.sort_unstable_by(|a, b| b.cmp(a));
        let ok = robot_ok(&world, 0.2);
        let lab = components(g.width as usize, g.height as usize, &ok);
        let mut rs = std::collections::HashMap::<u32, usize>::new();
        for &l in &lab {
            if l > 0 {
                *rs.entry(l).or_default() += 1;
            }
        }
        let mut rv: Vec<(usize, u32)> = rs.iter().map(|(&l, &n)| (n, l)).collect();
        rv.sort_unstable_by(|a, b| b.cmp(a));
        let ok_total: usize = rv.iter().map(|x| x.0).sum();
        println!(
            "{m}: {}x{} free {:.1} m2 (stage rule {:.1} m2), free comps {} largest {:.1} m2 next {:?}; robot-ok {:.1} m2 in {} comps, largest {:.1} m2, next {:?} m2",
            g.width,
            g.height,
            world.free_area_m2(),
            stage.free_area_m2(),
            sv.len(),
            sv[0] as f64 * a,
            sv.iter().skip(1).take(4).map(|&n| (n as f64 * a * 10.0).round() / 10.0).collect::<Vec<_>>(),
            ok_total as f64 * a,
            rv.len(),
            rv[0].0 as f64 * a,
            rv.iter().skip(1).take(5).map(|x| (x.0 as f64 * a * 100.0).round() / 100.0).collect::<Vec<_>>()
        );
        save(&world, &lab, &ok, rv[0].1, &format!("/tmp/scratch/{m}.png"));
    }
}

#[test]
fn starts() {
    for (m, pts) in [
        (
            "uos_avz5floor_open",
            vec![(22.5, 15.3), (20.0, 16.0), (22.5, 16.0), (25.0, 16.5), (15.0, 16.0), (10.0, 16.0)],
        ),
        ("stage_hospital_section_40x18m", vec![(18.0, 12.1)]),
        ("stage_cave", vec![(2.0, 2.0)]),
    ] {
        let world =
            World::load(Path::new(&format!("/work/shared/maps/{m}.yaml")), FreeRule::MapServer).unwrap();
        let c = world.collider();
        for (x, y) in pts {
            let p = crate::geometry::WorldPoint::new(x, y);
            println!("{m} ({x}, {y}): free {} clearance {:.3}", world.is_free_point(p), c.clearance_m(p));
        }
        // best clearance along vertical line through the first point
        let (x0, _) = (22.5, 0.0);
        let g = *world.geometry();
        let mut best = (0.0, 0.0);
        for k in 0..(g.height) {
            let y = (k as f64 + 0.5) * g.resolution_m;
            let cl = c.clearance_m(crate::geometry::WorldPoint::new(x0, y));
            if cl > best.0 {
                best = (cl, y);
            }
        }
        println!("{m}: best at x={x0}: y={:.3} clearance {:.3}", best.1, best.0);
    }
}

#[test]
#[ignore]
fn bench_rays() {
    use rand::{Rng, SeedableRng};
    let w = resolve_world("cave", FreeRule::MapServer).unwrap().world;
    let parry = ParryRaycaster::new(&w);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let mut rays = Vec::new();
    while rays.len() < 200_000 {
        let p = crate::geometry::WorldPoint::new(rng.random_range(0.0..16.0), rng.random_range(0.0..16.0));
        if w.is_free_point(p) {
            rays.push((p, rng.random_range(-3.14159..3.14159)));
        }
    }
    for round in 0..3 {
        let t0 = std::time::Instant::now();
        let mut s = 0.0;
        let mut n = 0;
        for _ in 0..10 {
            for &(p, a) in &rays {
                s += w.cast_ray(p, a, 8.0).unwrap_or(8.0);
                n += 1;
            }
        }
        let dt = t0.elapsed().as_secs_f64();
        println!("round {round} DDA: {:.2} M rays/s (mean range {:.3})", n as f64 / dt / 1e6, s / n as f64);
        let t0 = std::time::Instant::now();
        let mut s = 0.0;
        let mut n = 0;
        for &(p, a) in &rays {
            s += parry.cast_ray(p, a, 8.0).unwrap_or(8.0);
            n += 1;
        }
        let dt = t0.elapsed().as_secs_f64();
        println!("round {round} parry: {:.3} M rays/s (mean range {:.3})", n as f64 / dt / 1e6, s / n as f64);
    }
    // scan-like: 181 beams from one pose
    let t0 = std::time::Instant::now();
    let mut n = 0;
    let mut s = 0.0;
    for &(p, _) in rays.iter().take(20_000) {
        for b in 0..181 {
            s += w.cast_ray(p, (b as f64).to_radians(), 8.0).unwrap_or(8.0);
            n += 1;
        }
    }
    println!("scan DDA: {:.2} M rays/s ({s:.0})", n as f64 / t0.elapsed().as_secs_f64() / 1e6);
}

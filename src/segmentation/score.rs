//! Scoring a segmentation against a ground-truth image, as the ipa room-segmentation benchmark
//! does (ipa320/ipa_coverage_planning, `ipa_room_segmentation/common/src/evaluation_segmentation.cpp`,
//! `computePrecisionRecall`; see `config/segmentation/README.md`).
//!
//! * Rooms: the ground truth is thresholded at grey > [`GT_FREE_ABOVE_GREY`]; every 8-connected
//!   white region is a room; regions of at most [`MIN_REGION_PIXELS`] pixels are dropped.
//! * Segments: the pixels of each label (0 ignored); segments of at most [`MIN_REGION_PIXELS`]
//!   pixels are dropped.
//! * With `O(s, g)` the pixels in segment `s` and room `g`: `precision(s) = max_g O(s,g) / |s|`,
//!   `recall(g) = max_s O(s,g) / |g|`; the means over segments and rooms ("micro" in the ipa code)
//!   and the pixel-pooled ratios `Σ_s max_g O / Σ_s |s|`, `Σ_g max_s O / Σ_g |g|` ("macro").

use super::SegmentationError;
use crate::world::GreyImage;
use serde::Serialize;

/// Ground-truth pixels with a grey value above this are room pixels (`> 250` in the ipa
/// evaluation).
pub const GT_FREE_ABOVE_GREY: u8 = 250;

/// Rooms and segments of at most this many pixels are ignored (ipa evaluation).
pub const MIN_REGION_PIXELS: usize = 100;

/// Recall and precision of a segmentation (see the module docs). With no room (no segment) the
/// recalls (precisions) are 0.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SegmentationScore {
    /// Mean over ground-truth rooms of `max_s O(s,g) / |g|`.
    pub recall_mean: f64,
    /// Mean over segments of `max_g O(s,g) / |s|`.
    pub precision_mean: f64,
    /// `Σ_g max_s O(s,g) / Σ_g |g|`.
    pub recall_pooled: f64,
    /// `Σ_s max_g O(s,g) / Σ_s |s|`.
    pub precision_pooled: f64,
    /// Segments scored (more than [`MIN_REGION_PIXELS`] pixels).
    pub segments: usize,
    /// Ground-truth rooms (more than [`MIN_REGION_PIXELS`] pixels).
    pub rooms: usize,
}

/// The rooms of a ground-truth image in grid order (row 0 = bottom image row): labels `1..=rooms`
/// for regions of more than [`MIN_REGION_PIXELS`] pixels, 0 elsewhere.
pub fn ground_truth_rooms(gt: &GreyImage) -> (Vec<u32>, usize) {
    let (w, h) = (gt.width as usize, gt.height as usize);
    let mut white = vec![false; w * h];
    for y in 0..h {
        let row = &gt.pixels[(h - 1 - y) * w..(h - y) * w];
        for (x, &v) in row.iter().enumerate() {
            white[y * w + x] = v > GT_FREE_ABOVE_GREY;
        }
    }
    let mut label = vec![0u32; w * h];
    let mut seen = vec![false; w * h];
    let mut rooms = 0u32;
    let mut stack = Vec::new();
    let mut members = Vec::new();
    for start in 0..w * h {
        if !white[start] || seen[start] {
            continue;
        }
        seen[start] = true;
        stack.push(start);
        members.clear();
        while let Some(i) = stack.pop() {
            members.push(i);
            let (x, y) = ((i % w) as i64, (i / w) as i64);
            for dy in -1..=1i64 {
                for dx in -1..=1i64 {
                    let (nx, ny) = (x + dx, y + dy);
                    if (dx, dy) == (0, 0) || nx < 0 || ny < 0 || nx >= w as i64 || ny >= h as i64 {
                        continue;
                    }
                    let q = ny as usize * w + nx as usize;
                    if white[q] && !seen[q] {
                        seen[q] = true;
                        stack.push(q);
                    }
                }
            }
        }
        let l = if members.len() > MIN_REGION_PIXELS {
            rooms += 1;
            rooms
        } else {
            0
        };
        for &i in &members {
            label[i] = l;
        }
    }
    (label, rooms as usize)
}

/// Scores `labels` (grid order, `width × height`, 0 = no segment) against the ground-truth image
/// `gt` (image order, top row first). Fails if the sizes differ.
pub fn score_against_ground_truth(
    labels: &[u32],
    width: usize,
    height: usize,
    gt: &GreyImage,
) -> Result<SegmentationScore, SegmentationError> {
    if gt.width as usize != width || gt.height as usize != height || gt.pixels.len() != width * height {
        return Err(SegmentationError::SizeMismatch {
            map_width: width,
            map_height: height,
            gt_width: gt.width as usize,
            gt_height: gt.height as usize,
        });
    }
    if labels.len() != width * height {
        return Err(SegmentationError::LabelCount { labels: labels.len(), width, height });
    }
    let (rooms, room_count) = ground_truth_rooms(gt);
    Ok(score_labels(labels, &rooms, room_count))
}

/// Scores segment labels against room labels of the same grid (0 = none in both).
pub fn score_labels(labels: &[u32], rooms: &[u32], room_count: usize) -> SegmentationScore {
    let max_label = labels.iter().copied().max().unwrap_or(0) as usize;
    let mut seg_size = vec![0usize; max_label + 1];
    for &l in labels {
        seg_size[l as usize] += 1;
    }
    // Compact the kept segments to 0..segments.
    let mut seg_index = vec![usize::MAX; max_label + 1];
    let mut segments = 0;
    for l in 1..=max_label {
        if seg_size[l] > MIN_REGION_PIXELS {
            seg_index[l] = segments;
            segments += 1;
        }
    }
    let mut room_size = vec![0usize; room_count + 1];
    let mut overlap = vec![0usize; segments * room_count.max(1)];
    for (&l, &g) in labels.iter().zip(rooms) {
        room_size[g as usize] += 1;
        let s = seg_index[l as usize];
        if s != usize::MAX && g != 0 {
            overlap[s * room_count + g as usize - 1] += 1;
        }
    }
    let ratio = |a: usize, b: usize| if b == 0 { 0.0 } else { a as f64 / b as f64 };
    let (mut p_sum, mut p_hit, mut p_all) = (0.0, 0, 0);
    for l in 1..=max_label {
        let s = seg_index[l];
        if s == usize::MAX {
            continue;
        }
        let best = overlap[s * room_count..(s + 1) * room_count].iter().copied().max().unwrap_or(0);
        p_sum += ratio(best, seg_size[l]);
        p_hit += best;
        p_all += seg_size[l];
    }
    let (mut r_sum, mut r_hit, mut r_all) = (0.0, 0, 0);
    for g in 0..room_count {
        let best = (0..segments).map(|s| overlap[s * room_count + g]).max().unwrap_or(0);
        r_sum += ratio(best, room_size[g + 1]);
        r_hit += best;
        r_all += room_size[g + 1];
    }
    SegmentationScore {
        recall_mean: if room_count == 0 { 0.0 } else { r_sum / room_count as f64 },
        precision_mean: if segments == 0 { 0.0 } else { p_sum / segments as f64 },
        recall_pooled: ratio(r_hit, r_all),
        precision_pooled: ratio(p_hit, p_all),
        segments,
        rooms: room_count,
    }
}

//! The test camera's picture: the session's clock drawn in every frame in a form a program reads back, a
//! band of 34 blocks across the middle of the frame: a white start block, the session time in milliseconds
//! as 32 bits (white for 1, most significant first), a black end block. Blocks of 18 pixels or more survive
//! a video codec's losses. Plain arithmetic on pixels.

/// Blocks in the band: start, 32 bits, end.
const BLOCKS: usize = 34;

/// An RGB frame (`width * height * 3` bytes) showing `ms`.
pub fn draw(ms: u64, width: usize, height: usize) -> Vec<u8> {
    let mut rgb = vec![96u8; width * height * 3];
    let block = width / BLOCKS;
    let (top, bottom) = (height * 2 / 5, height * 3 / 5);
    let bits = u32::try_from(ms).unwrap_or(u32::MAX);
    // one row of the band, copied into each of its rows
    let mut band = vec![96u8; width * 3];
    for b in 0..BLOCKS {
        let white = match b {
            0 => true,
            33 => false,
            _ => bits >> (32 - b) & 1 == 1,
        };
        band[b * block * 3..(b + 1) * block * 3].fill(if white { 255 } else { 0 });
    }
    for row in rgb.chunks_exact_mut(width * 3).take(bottom).skip(top) {
        row.copy_from_slice(&band);
    }
    rgb
}

/// The milliseconds drawn in an RGB frame, when it shows the band.
pub fn read(rgb: &[u8], width: usize, height: usize) -> Option<u64> {
    if rgb.len() < width * height * 3 || width < BLOCKS {
        return None;
    }
    let block = width / BLOCKS;
    let y = height / 2;
    let level = |b: usize| {
        let x = b * block + block / 2;
        let i = (y * width + x) * 3;
        (u32::from(rgb[i]) + u32::from(rgb[i + 1]) + u32::from(rgb[i + 2])) / 3
    };
    if level(0) < 192 || level(33) > 64 {
        return None;
    }
    let mut ms = 0u64;
    for b in 1..33 {
        ms = ms << 1 | u64::from(level(b) >= 128);
    }
    Some(ms)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_drawn_clock_reads_back() {
        for ms in [0, 1, 999, 61_500, 3_600_000 * 3 + 17] {
            assert_eq!(read(&draw(ms, 640, 480), 640, 480), Some(ms));
        }
        assert_eq!(read(&vec![96; 640 * 480 * 3], 640, 480), None);
    }
}

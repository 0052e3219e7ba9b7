//! A diverging colour map (blue = inside / negative, green = zero, red =
//! outside / positive, as deviation maps are usually drawn) and a legend — a
//! colour bar with its end and middle values — drawn onto a finished picture.

use super::Image;

/// The colour of map index `i` (0 = −range, 128 ≈ 0, 255 = +range).
pub fn diverging(i: u8) -> [u8; 3] {
    let t = f64::from(i) / 255.0 * 2.0 - 1.0; // −1..1
    let stops: [(f64, [f64; 3]); 5] = [
        (-1.0, [30.0, 60.0, 220.0]),
        (-0.5, [40.0, 190.0, 230.0]),
        (0.0, [60.0, 200.0, 60.0]),
        (0.5, [240.0, 220.0, 40.0]),
        (1.0, [220.0, 30.0, 30.0]),
    ];
    for w in stops.windows(2) {
        let ((a, ca), (b, cb)) = (w[0], w[1]);
        if t <= b {
            let f = ((t - a) / (b - a)).clamp(0.0, 1.0);
            return [0, 1, 2].map(|k| (ca[k] + f * (cb[k] - ca[k])).round() as u8);
        }
    }
    [220, 30, 30]
}

/// The map index of value `v` on the symmetric scale ±`range`.
pub fn index_of(v: f64, range: f64) -> u8 {
    if range.is_nan() || range <= 0.0 {
        return 128;
    }
    ((v / range).clamp(-1.0, 1.0) * 127.5 + 127.5).round() as u8
}

/// 3×5 glyphs of the characters a number needs.
fn glyph(c: char) -> Option<[u8; 5]> {
    Some(match c {
        '0' => [7, 5, 5, 5, 7],
        '1' => [2, 6, 2, 2, 7],
        '2' => [7, 1, 7, 4, 7],
        '3' => [7, 1, 7, 1, 7],
        '4' => [5, 5, 7, 1, 1],
        '5' => [7, 4, 7, 1, 7],
        '6' => [7, 4, 7, 5, 7],
        '7' => [7, 1, 1, 1, 1],
        '8' => [7, 5, 7, 5, 7],
        '9' => [7, 5, 7, 1, 7],
        '-' => [0, 0, 7, 0, 0],
        '+' => [0, 2, 7, 2, 0],
        '.' => [0, 0, 0, 0, 2],
        'e' => [0, 7, 7, 4, 7],
        _ => return None,
    })
}

fn put(img: &mut Image, x: i64, y: i64, c: [u8; 3]) {
    if x >= 0 && y >= 0 && (x as u32) < img.width && (y as u32) < img.height {
        let k = 3 * (y as usize * img.width as usize + x as usize);
        img.rgb[k..k + 3].copy_from_slice(&c);
    }
}

fn text(img: &mut Image, x: i64, y: i64, s: &str, scale: i64) {
    let mut cx = x;
    for ch in s.chars() {
        if let Some(g) = glyph(ch) {
            for (row, bits) in g.iter().enumerate() {
                for col in 0..3 {
                    if bits & (4 >> col) != 0 {
                        for dy in 0..scale {
                            for dx in 0..scale {
                                put(
                                    img,
                                    cx + col * scale + dx,
                                    y + row as i64 * scale + dy,
                                    [0; 3],
                                );
                            }
                        }
                    }
                }
            }
        }
        cx += 4 * scale;
    }
}

/// Draws a vertical colour bar at the right edge of `img` for the scale
/// ±`range`, labelled with +range, 0 and −range.
pub fn draw_legend(img: &mut Image, range: f64) {
    let (w, h) = (i64::from(img.width), i64::from(img.height));
    let scale = (h / 250).max(1);
    let bar_w = 6 * scale;
    let (top, bottom) = (h / 8, h - h / 8);
    let label = |v: f64| format!("{v:+.3e}").replace("e0", "e");
    let text_w = 4 * scale * label(-range).len() as i64;
    let x0 = w - bar_w - text_w - 6 * scale;
    for y in top..bottom {
        let f = (bottom - 1 - y) as f64 / (bottom - 1 - top).max(1) as f64;
        let c = diverging((f * 255.0).round() as u8);
        for x in x0..x0 + bar_w {
            put(img, x, y, c);
        }
    }
    let tx = x0 + bar_w + 2 * scale;
    let half = 5 * scale / 2;
    text(img, tx, top - half, &label(range), scale);
    text(img, tx, (top + bottom) / 2 - half, "0", scale);
    text(img, tx, bottom - 1 - half, &label(-range), scale);
}

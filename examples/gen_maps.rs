//! Generates the project's own maps in `maps/` (run: `cargo run --example gen_maps`).
//!
//! Maps are drawn from rectangles in world coordinates so the layouts read
//! as plain data; the PGM files are committed, this program is how they were made.

use image::{GrayImage, Luma};
use std::path::Path;

struct Canvas {
    img: GrayImage,
    res: f64,
}

impl Canvas {
    fn new(w_m: f64, h_m: f64, res: f64, fill: u8) -> Self {
        let w = (w_m / res).round() as u32;
        let h = (h_m / res).round() as u32;
        Self {
            img: GrayImage::from_pixel(w, h, Luma([fill])),
            res,
        }
    }

    /// Fill the world rectangle [x0, x1] × [y0, y1] (y up; image row 0 is the top).
    fn rect(&mut self, x0: f64, y0: f64, x1: f64, y1: f64, v: u8) {
        let (w, h) = (self.img.width() as i64, self.img.height() as i64);
        let i0 = ((x0 / self.res).round() as i64).clamp(0, w);
        let i1 = ((x1 / self.res).round() as i64).clamp(0, w);
        let j0 = ((y0 / self.res).round() as i64).clamp(0, h);
        let j1 = ((y1 / self.res).round() as i64).clamp(0, h);
        for j in j0..j1 {
            for i in i0..i1 {
                self.img.put_pixel(i as u32, (h - 1 - j) as u32, Luma([v]));
            }
        }
    }

    fn border(&mut self, t: f64) {
        let (w, h) = (
            self.img.width() as f64 * self.res,
            self.img.height() as f64 * self.res,
        );
        self.rect(0.0, 0.0, w, t, 0);
        self.rect(0.0, h - t, w, h, 0);
        self.rect(0.0, 0.0, t, h, 0);
        self.rect(w - t, 0.0, w, h, 0);
    }

    fn save(&self, path: &Path) {
        let mut buf = Vec::new();
        let mut enc = image::codecs::pnm::PnmEncoder::new(&mut buf).with_subtype(
            image::codecs::pnm::PnmSubtype::Graymap(image::codecs::pnm::SampleEncoding::Binary),
        );
        enc.encode(
            self.img.as_raw().as_slice(),
            self.img.width(),
            self.img.height(),
            image::ExtendedColorType::L8,
        )
        .expect("encode pgm");
        std::fs::write(path, buf).expect("write pgm");
    }
}

const FREE: u8 = 254;
const UNKNOWN: u8 = 205;

fn main() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("maps");

    // Warehouse: 20 × 12 m, five shelf rows reaching the back wall (dead-end
    // aisles open to the front aisle), a pillar in the right aisle, a fenced
    // unknown storage corner.
    let mut c = Canvas::new(20.0, 12.0, 0.05, FREE);
    c.border(0.15);
    for x in [3.0, 6.0, 9.0, 12.0, 15.0] {
        c.rect(x, 3.0, x + 0.8, 11.85, 0);
    }
    c.rect(17.6, 4.8, 18.4, 5.6, 0);
    c.rect(0.15, 10.0, 2.2, 11.85, UNKNOWN);
    c.save(&dir.join("shelves.pgm"));

    // Office: 16 × 10 m, a corridor, three rooms with doors.
    let mut c = Canvas::new(16.0, 10.0, 0.05, FREE);
    c.border(0.15);
    c.rect(0.15, 6.0, 16.0, 6.15, 0); // corridor wall, doors cut below
    for (x0, x1) in [(2.0, 3.2), (7.5, 8.7), (12.5, 13.7)] {
        c.rect(x0, 6.0, x1, 6.15, FREE);
    }
    for x in [5.3, 10.6] {
        c.rect(x, 6.15, x + 0.15, 10.0, 0);
    }
    c.rect(4.0, 2.0, 5.0, 3.0, 0); // pillars in the open hall
    c.rect(10.0, 2.5, 11.0, 3.5, 0);
    c.save(&dir.join("office.pgm"));

    // Office friction mask: black = polished wet floor, white = nominal.
    let mut m = Canvas::new(16.0, 10.0, 0.1, 255);
    m.rect(6.5, 0.8, 8.5, 5.2, 0);
    m.rect(8.5, 0.8, 9.0, 5.2, 128);
    m.save(&dir.join("office_mask.pgm"));
}

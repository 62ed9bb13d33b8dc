//! The one font the plots draw text with (Debian's fonts-dejavu-core,
//! installed by tools/deps), registered once per process.

use plotters::style::FontStyle;
use std::sync::OnceLock;

pub const FONT_PATH: &str = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf";
/// Registers [`FONT_PATH`] as "sans-serif" once per process; false if it is
/// missing or unreadable (then there is no text to draw with).
pub fn font_available() -> bool {
    static FONT: OnceLock<bool> = OnceLock::new();
    *FONT.get_or_init(|| match std::fs::read(FONT_PATH) {
        Ok(bytes) => {
            let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
            plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok()
        }
        Err(_) => false,
    })
}

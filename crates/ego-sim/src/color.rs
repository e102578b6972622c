//! Named colours: the words instructions use and the pixels they become.

/// The colour names a scene may use (besides `#rrggbb`), with their sRGB value.
pub const PALETTE: &[(&str, [u8; 3])] = &[
    ("red", [200, 30, 30]),
    ("dark red", [120, 20, 25]),
    ("green", [40, 160, 60]),
    ("dark green", [20, 90, 40]),
    ("blue", [40, 70, 200]),
    ("light blue", [120, 170, 230]),
    ("navy", [25, 35, 90]),
    ("yellow", [230, 210, 40]),
    ("orange", [235, 130, 30]),
    ("purple", [120, 50, 160]),
    ("pink", [240, 130, 180]),
    ("brown", [120, 75, 40]),
    ("black", [25, 25, 28]),
    ("white", [235, 235, 235]),
    ("grey", [128, 128, 128]),
    ("gray", [128, 128, 128]),
    ("light grey", [190, 190, 190]),
    ("dark grey", [70, 70, 72]),
    ("beige", [215, 195, 160]),
    ("cream", [240, 230, 200]),
    ("teal", [30, 130, 130]),
    ("cyan", [60, 200, 220]),
    ("maroon", [110, 30, 45]),
    ("olive", [120, 120, 40]),
    ("khaki", [190, 175, 120]),
    ("wood", [150, 105, 60]),
    ("light wood", [190, 150, 100]),
    ("skin", [225, 180, 150]),
    ("tan skin", [190, 140, 105]),
    ("dark skin", [120, 80, 55]),
    ("silver", [180, 185, 190]),
    ("gold", [210, 170, 50]),
];

/// The RGB value of a colour name or `#rrggbb`; `None` if unknown.
pub fn parse_color(name: &str) -> Option<[u8; 3]> {
    let n = name.trim();
    if let Some(hex) = n.strip_prefix('#') {
        if hex.len() != 6 || !hex.is_ascii() {
            return None;
        }
        let c = |i: usize| u8::from_str_radix(&hex[i..i + 2], 16).ok();
        return Some([c(0)?, c(2)?, c(4)?]);
    }
    let lower = n.to_ascii_lowercase();
    PALETTE.iter().find(|(k, _)| *k == lower).map(|(_, v)| *v)
}

/// A colour that is known valid (validated scenes), with a visible fallback.
pub(crate) fn rgb(name: &str) -> [u8; 3] {
    parse_color(name).unwrap_or([255, 0, 255])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_hex_parse() {
        assert_eq!(parse_color("Red"), Some([200, 30, 30]));
        assert_eq!(parse_color("#ff0010"), Some([255, 0, 16]));
        assert_eq!(parse_color("gren"), None);
        assert_eq!(parse_color("#ff00"), None);
    }
}

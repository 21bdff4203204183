//! report.html: one self-contained page per run folder (the pictures inlined as base64 PNG),
//! with the inputs, the figures, the derived results and the timings, readable at a glance and
//! by a browser with no network.

use crate::error::Result;
use crate::output::OutDir;
use base64::Engine;

pub enum Block {
    /// A heading of the page's second level.
    Heading(String),
    Paragraph(String),
    /// Rows of (name, value).
    Table(Vec<(String, String)>),
    /// A table with a header row.
    Grid(Vec<String>, Vec<Vec<String>>),
    /// A PNG file of the run folder, with its caption.
    Image {
        file: String,
        caption: String,
    },
    /// Preformatted text (the inputs as JSON).
    Pre(String),
}

pub struct Report {
    pub title: String,
    pub blocks: Vec<Block>,
}

/// Text for HTML.
pub fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

const STYLE: &str = "body{font-family:sans-serif;max-width:1000px;margin:2em auto;color:#222}\
table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:3px 8px;text-align:left}\
th{background:#eee}figure{margin:1.5em 0}img{max-width:100%;border:1px solid #ddd}\
figcaption{font-size:90%;color:#444}pre{background:#f6f6f6;padding:1em;overflow-x:auto;font-size:85%}";

/// The page's HTML, the images read from `out`'s folder (one that is missing is said so).
pub fn html(out: &OutDir, r: &Report) -> String {
    let mut h = String::new();
    h.push_str("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>");
    h.push_str(&escape(&r.title));
    h.push_str("</title><style>");
    h.push_str(STYLE);
    h.push_str("</style></head><body>\n<h1>");
    h.push_str(&escape(&r.title));
    h.push_str("</h1>\n");
    for b in &r.blocks {
        match b {
            Block::Heading(t) => h.push_str(&format!("<h2>{}</h2>\n", escape(t))),
            Block::Paragraph(t) => h.push_str(&format!("<p>{}</p>\n", escape(t))),
            Block::Table(rows) => {
                h.push_str("<table>\n");
                for (k, v) in rows {
                    h.push_str(&format!("<tr><th>{}</th><td>{}</td></tr>\n", escape(k), escape(v)));
                }
                h.push_str("</table>\n");
            }
            Block::Grid(head, rows) => {
                h.push_str("<table>\n<tr>");
                for c in head {
                    h.push_str(&format!("<th>{}</th>", escape(c)));
                }
                h.push_str("</tr>\n");
                for row in rows {
                    h.push_str("<tr>");
                    for c in row {
                        h.push_str(&format!("<td>{}</td>", escape(c)));
                    }
                    h.push_str("</tr>\n");
                }
                h.push_str("</table>\n");
            }
            Block::Image { file, caption } => match std::fs::read(out.path.join(file)) {
                Ok(bytes) => h.push_str(&format!(
                    "<figure><img alt=\"{}\" src=\"data:image/png;base64,{}\"><figcaption>{}</figcaption></figure>\n",
                    escape(file),
                    base64::engine::general_purpose::STANDARD.encode(bytes),
                    escape(caption)
                )),
                Err(e) => h.push_str(&format!("<p>({}: not available: {})</p>\n", escape(file), escape(&e.to_string()))),
            },
            Block::Pre(t) => h.push_str(&format!("<pre>{}</pre>\n", escape(t))),
        }
    }
    h.push_str("</body></html>\n");
    h
}

/// Writes OUT/report.html.
pub fn write(out: &OutDir, r: &Report) -> Result<()> {
    out.write("report.html", html(out, r).as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_is_escaped_and_images_inlined() {
        let dir = tempfile::tempdir().unwrap();
        let out = OutDir::open(dir.path(), false).unwrap();
        out.write("a.png", b"\x89PNG\r\n\x1a\nxyz").unwrap();
        let r = Report {
            title: "a <b> & c".into(),
            blocks: vec![
                Block::Table(vec![("σH".into(), "50 MPa".into())]),
                Block::Image {
                    file: "a.png".into(),
                    caption: "pic".into(),
                },
                Block::Image {
                    file: "missing.png".into(),
                    caption: "none".into(),
                },
            ],
        };
        let h = html(&out, &r);
        assert!(h.contains("<title>a &lt;b&gt; &amp; c</title>"));
        assert!(h.contains("<tr><th>σH</th><td>50 MPa</td></tr>"));
        let b64 = base64::engine::general_purpose::STANDARD.encode(b"\x89PNG\r\n\x1a\nxyz");
        assert!(h.contains(&format!("src=\"data:image/png;base64,{b64}\"")));
        assert!(h.contains("missing.png: not available"));
    }
}

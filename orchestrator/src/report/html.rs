//! A self-contained HTML page: inline CSS, figures as `data:` URIs, a few
//! lines of script that check, on load, that every figure was decoded and no
//! script error happened (the headless-browser test reads the result from
//! the `<body>` attributes). Nothing is fetched from the network.

use std::fmt::Write as _;

use crate::plot::escape;

/// Standard base64 (RFC 4648) of `bytes`.
#[must_use]
pub fn base64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for c in bytes.chunks(3) {
        let n = (u32::from(c[0]) << 16)
            | (u32::from(*c.get(1).unwrap_or(&0)) << 8)
            | u32::from(*c.get(2).unwrap_or(&0));
        for k in 0..4 {
            if k <= c.len() {
                out.push(A[(n >> (18 - 6 * k)) as usize & 63] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

const STYLE: &str = r#"
body { font-family: "DejaVu Sans", "Helvetica Neue", Arial, sans-serif; margin: 0 auto; max-width: 1100px; padding: 1.2em 2em 4em; color: #222; line-height: 1.45; }
h1 { font-size: 1.6em; margin-bottom: 0.2em; } h2 { font-size: 1.25em; margin-top: 1.8em; border-bottom: 1px solid #ddd; padding-bottom: 0.2em; }
p.lead { color: #555; margin-top: 0; }
table { border-collapse: collapse; margin: 0.6em 0 1em; font-size: 0.92em; }
th, td { border: 1px solid #ddd; padding: 0.25em 0.6em; text-align: right; } th { background: #f5f5f5; }
td.l, th.l { text-align: left; }
figure.vbi-figure { margin: 1em 0 1.6em; } figure.vbi-figure img { max-width: 100%; height: auto; border: 1px solid #eee; }
figcaption { font-size: 0.9em; color: #444; margin-top: 0.3em; }
.kpi { display: inline-block; margin: 0 1.4em 0.6em 0; } .kpi b { display: block; font-size: 1.4em; }
.warn { color: #a33; } .muted { color: #777; font-size: 0.9em; }
nav a { margin-right: 1em; }
"#;

/// The check run on load: figures decoded, no script errors.
const SCRIPT: &str = r#"
window.vbiErrors = [];
window.addEventListener('error', function (e) { window.vbiErrors.push(String(e.message || (e.target && e.target.id) || e.type)); }, true);
window.addEventListener('load', function () {
  var figs = Array.prototype.slice.call(document.querySelectorAll('figure.vbi-figure'));
  var ok = figs.filter(function (f) { var i = f.querySelector('img'); return i && i.complete && i.naturalWidth > 0; });
  document.body.setAttribute('data-figures', String(figs.length));
  document.body.setAttribute('data-figures-rendered', String(ok.length));
  document.body.setAttribute('data-missing', figs.filter(function (f) { return ok.indexOf(f) < 0; }).map(function (f) { return f.id; }).join(' '));
  document.body.setAttribute('data-errors', String(window.vbiErrors.length));
});
"#;

/// A page under construction.
#[derive(Debug, Default)]
pub struct Page {
    title: String,
    body: String,
    figures: Vec<String>,
}

impl Page {
    /// An empty page.
    #[must_use]
    pub fn new(title: &str) -> Self {
        Self {
            title: title.to_owned(),
            ..Self::default()
        }
    }

    /// Raw HTML (already escaped).
    pub fn raw(&mut self, html: &str) {
        self.body.push_str(html);
        self.body.push('\n');
    }

    /// A section heading.
    pub fn h2(&mut self, id: &str, text: &str) {
        let _ = writeln!(self.body, r#"<h2 id="{id}">{}</h2>"#, escape(text));
    }

    /// A paragraph of text.
    pub fn p(&mut self, text: &str) {
        let _ = writeln!(self.body, "<p>{}</p>", escape(text));
    }

    /// A muted note.
    pub fn note(&mut self, text: &str) {
        let _ = writeln!(self.body, r#"<p class="muted">{}</p>"#, escape(text));
    }

    /// Headline numbers: (label, value) boxes.
    pub fn kpis(&mut self, items: &[(String, String)]) {
        self.body.push_str("<div>");
        for (label, value) in items {
            let _ = write!(
                self.body,
                r#"<span class="kpi">{}<b>{}</b></span>"#,
                escape(label),
                escape(value)
            );
        }
        self.body.push_str("</div>\n");
    }

    /// A table; the first `left` columns are left-aligned.
    pub fn table(&mut self, head: &[String], rows: &[Vec<String>], left: usize) {
        self.body.push_str("<table>");
        if head.iter().any(|h| !h.is_empty()) {
            self.body.push_str("<thead><tr>");
            for (k, h) in head.iter().enumerate() {
                let c = if k < left { r#" class="l""# } else { "" };
                let _ = write!(self.body, "<th{c}>{}</th>", escape(h));
            }
            self.body.push_str("</tr></thead>");
        }
        self.body.push_str("<tbody>\n");
        for r in rows {
            self.body.push_str("<tr>");
            for (k, v) in r.iter().enumerate() {
                let c = if k < left { r#" class="l""# } else { "" };
                let _ = write!(self.body, "<td{c}>{}</td>", escape(v));
            }
            self.body.push_str("</tr>\n");
        }
        self.body.push_str("</tbody></table>\n");
    }

    /// A figure: the SVG embedded as a `data:` URI (vector, crisp at any
    /// zoom, isolated from the page's styles), with a caption.
    pub fn figure(&mut self, id: &str, svg: &str, caption: &str) {
        let width = svg
            .split_once("width=\"")
            .and_then(|(_, r)| r.split_once('"'))
            .map_or("760", |(w, _)| w);
        let _ = writeln!(
            self.body,
            r#"<figure class="vbi-figure" id="fig-{id}"><img alt="{}" width="{width}" src="data:image/svg+xml;base64,{}"><figcaption>{}</figcaption></figure>"#,
            escape(caption),
            base64(svg.as_bytes()),
            escape(caption)
        );
        self.figures.push(format!("fig-{id}"));
    }

    /// Ids of the figures added so far.
    #[must_use]
    pub fn figure_ids(&self) -> &[String] {
        &self.figures
    }

    /// The finished document.
    #[must_use]
    pub fn finish(self) -> String {
        format!(
            "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\n<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n<meta name=\"generator\" content=\"vbi {}\">\n<meta name=\"vbi-figures\" content=\"{}\">\n<title>{}</title>\n<style>{STYLE}</style>\n<script>{SCRIPT}</script>\n</head><body>\n{}\n</body></html>\n",
            env!("CARGO_PKG_VERSION"),
            self.figures.join(" "),
            escape(&self.title),
            self.body
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_rfc4648_vectors() {
        for (a, b) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(a.as_bytes()), b);
        }
    }
}

//! The HTML page skeleton and escaping shared by every report: one
//! stylesheet, no scripts, no external resources (a report is a single
//! self-contained file).

use core::fmt;

/// The stylesheet every report shares. Class names: `sub` (subtitle),
/// `note` (a muted paragraph), `notes` (a highlighted box), `yes`/`no`
/// (verdict words), `grid` (two columns of plots).
pub const BASE_STYLE: &str = r#"
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:24px auto;max-width:1180px;color:#222;background:#fff;line-height:1.4}
h1{font-size:26px;margin:0 0 4px}h2{font-size:21px;margin:28px 0 8px;border-bottom:2px solid #ddd;padding-bottom:4px}
.sub{color:#555;margin:0 0 16px}
table{border-collapse:collapse;margin:8px 0;font-variant-numeric:tabular-nums}
th,td{padding:4px 10px;border-bottom:1px solid #e4e4e4;text-align:right}th{background:#f4f4f4}
td:first-child,th:first-child{text-align:left}
.yes{color:#17802f;font-weight:600}.no{color:#b3261e;font-weight:600}
.note{color:#555;font-size:14px}
.notes{background:#fff8e1;border-left:4px solid #f2b600;padding:8px 14px;margin:14px 0}
.grid{display:grid;grid-template-columns:repeat(2,minmax(0,1fr));gap:10px;align-items:start}
.grid svg{width:100%;height:auto;border:1px solid #eee}
svg{display:block;margin:6px 0;max-width:100%;height:auto}
"#;

/// Escapes text for HTML element content and (quoted) attribute values:
/// `&` `<` `>` `"` `'` become entities, everything else is kept.
pub fn escape_html(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            _ => out.push(c),
        }
    }
    out
}

/// A report page being written: [`Page::new`] writes the head (title and
/// [`BASE_STYLE`] plus the report's own rules), the body is appended with
/// the methods below or `write!`, and [`Page::finish`] closes it.
#[derive(Debug, Clone)]
pub struct Page {
    html: String,
}

impl Page {
    /// Starts a page titled `title` (escaped), with `extra_style` (CSS
    /// rules of this report only) after the shared stylesheet.
    pub fn new(title: &str, extra_style: &str) -> Self {
        let mut html = String::with_capacity(1 << 16);
        html.push_str(
            "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
             <meta name=\"viewport\" content=\"width=device-width\"><title>",
        );
        html.push_str(&escape_html(title));
        html.push_str("</title><style>");
        html.push_str(BASE_STYLE);
        html.push_str(extra_style);
        html.push_str("</style></head><body>\n");
        Self { html }
    }

    /// The page's `<h1>` (escaped).
    pub fn heading(&mut self, text: &str) {
        self.tag("h1", None, text);
    }

    /// Starts a section: an `<h2>` (escaped).
    pub fn section(&mut self, title: &str) {
        self.tag("h2", None, title);
    }

    /// A paragraph of plain text (escaped), with an optional class.
    pub fn paragraph(&mut self, class: Option<&str>, text: &str) {
        self.tag("p", class, text);
    }

    /// Markup the caller built (tables, SVG): appended as is.
    pub fn push_html(&mut self, html: &str) {
        self.html.push_str(html);
    }

    /// Closes the body and returns the whole page.
    pub fn finish(mut self) -> String {
        self.html.push_str("</body></html>\n");
        self.html
    }

    fn tag(&mut self, tag: &str, class: Option<&str>, text: &str) {
        self.html.push('<');
        self.html.push_str(tag);
        if let Some(class) = class {
            self.html.push_str(" class=\"");
            self.html.push_str(&escape_html(class));
            self.html.push('"');
        }
        self.html.push('>');
        self.html.push_str(&escape_html(text));
        self.html.push_str("</");
        self.html.push_str(tag);
        self.html.push_str(">\n");
    }
}

impl fmt::Write for Page {
    /// Raw markup, as [`Page::push_html`].
    fn write_str(&mut self, s: &str) -> fmt::Result {
        self.html.push_str(s);
        Ok(())
    }
}

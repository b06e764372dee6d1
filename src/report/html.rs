//! A self-contained HTML page: headings, text, tables and figures, with every figure's SVG
//! inlined so the page opens from disk with no server and no sibling files.
//!
//! Everything written through [`HtmlPage`] is escaped except the SVG documents, which come from
//! our own plot writer.

use std::fmt::Write as _;
use std::path::Path;

use crate::error::{Error, Result};
use crate::report::write::ensure_parent;

/// Tone of a verdict box.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Tone {
    /// Nothing wrong.
    Good,
    /// Worth a look.
    Warn,
    /// Act on it.
    Bad,
    /// No verdict possible (e.g. not resolvable).
    Neutral,
}

impl Tone {
    fn class(self) -> &'static str {
        match self {
            Tone::Good => "good",
            Tone::Warn => "warn",
            Tone::Bad => "bad",
            Tone::Neutral => "neutral",
        }
    }
}

/// A page under construction.
#[derive(Debug, Clone)]
pub struct HtmlPage {
    title: String,
    body: String,
}

/// `&`, `<`, `>`, `"` and `'` as entities.
pub fn escape(text: &str) -> String {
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

const STYLE: &str = "body{font-family:'DejaVu Sans',Verdana,sans-serif;margin:2em auto;max-width:1100px;\
color:#222;line-height:1.4}h1{font-size:1.6em}h2{font-size:1.25em;border-bottom:1px solid #ccc;\
margin-top:1.6em}table{border-collapse:collapse;margin:0.6em 0;font-size:0.9em}\
th,td{border:1px solid #ccc;padding:3px 8px;text-align:right}th{background:#f3f3f3}\
td:first-child,th:first-child{text-align:left}.verdict{padding:0.8em 1.2em;border-radius:6px;\
margin:1em 0;font-size:1.1em}.good{background:#e3f4e8;border:2px solid #2a8a4a}\
.warn{background:#fff4dc;border:2px solid #c08a00}.bad{background:#fde4e1;border:2px solid #b3261e}\
.neutral{background:#eef1f6;border:2px solid #6b7a90}figure{margin:1em 0}figure svg{width:100%;\
height:auto;max-width:1000px}figcaption{font-size:0.9em;color:#555}.note{color:#555;font-size:0.9em}";

impl HtmlPage {
    /// An empty page titled `title` (also its first heading).
    pub fn new(title: &str) -> HtmlPage {
        let mut p = HtmlPage {
            title: title.to_string(),
            body: String::new(),
        };
        let _ = writeln!(p.body, "<h1>{}</h1>", escape(title));
        p
    }

    /// A section heading.
    pub fn heading(&mut self, text: &str) -> &mut Self {
        let _ = writeln!(self.body, "<h2>{}</h2>", escape(text));
        self
    }

    /// A paragraph of plain text.
    pub fn paragraph(&mut self, text: &str) -> &mut Self {
        let _ = writeln!(self.body, "<p>{}</p>", escape(text));
        self
    }

    /// A smaller, grey paragraph (method notes, conventions).
    pub fn note(&mut self, text: &str) -> &mut Self {
        let _ = writeln!(self.body, "<p class=\"note\">{}</p>", escape(text));
        self
    }

    /// A coloured box with a headline and detail lines (the verdict, first on the page).
    pub fn verdict(&mut self, tone: Tone, headline: &str, lines: &[String]) -> &mut Self {
        let _ = write!(
            self.body,
            "<div class=\"verdict {}\"><strong>{}</strong>",
            tone.class(),
            escape(headline)
        );
        if !lines.is_empty() {
            self.body.push_str("<ul>");
            for l in lines {
                let _ = write!(self.body, "<li>{}</li>", escape(l));
            }
            self.body.push_str("</ul>");
        }
        self.body.push_str("</div>\n");
        self
    }

    /// A table with a header row; every cell is text.
    pub fn table(&mut self, header: &[&str], rows: &[Vec<String>]) -> &mut Self {
        self.body.push_str("<table><thead><tr>");
        for h in header {
            let _ = write!(self.body, "<th>{}</th>", escape(h));
        }
        self.body.push_str("</tr></thead><tbody>\n");
        for r in rows {
            self.body.push_str("<tr>");
            for c in r {
                let _ = write!(self.body, "<td>{}</td>", escape(c));
            }
            self.body.push_str("</tr>\n");
        }
        self.body.push_str("</tbody></table>\n");
        self
    }

    /// Inlines the SVG file `svg_path` (written by `report::plot`) with a caption.
    ///
    /// # Errors
    /// [`Error::Io`] naming the SVG file when it cannot be read.
    pub fn figure(&mut self, svg_path: &Path, caption: &str) -> Result<&mut Self> {
        let svg = std::fs::read_to_string(svg_path).map_err(|e| Error::io(svg_path, e))?;
        // Drop any XML prolog: inside HTML the <svg> element stands alone.
        let start = svg.find("<svg").unwrap_or(0);
        let _ = writeln!(
            self.body,
            "<figure>{}<figcaption>{}</figcaption></figure>",
            &svg[start..],
            escape(caption)
        );
        Ok(self)
    }

    /// The whole document.
    pub fn render(&self) -> String {
        format!(
            "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
             <meta name=\"generator\" content=\"axlediag {}\"><title>{}</title>\
             <style>{}</style></head>\n<body>\n{}</body></html>\n",
            env!("CARGO_PKG_VERSION"),
            escape(&self.title),
            STYLE,
            self.body
        )
    }

    /// Writes the document to `path` (creating the folder).
    ///
    /// # Errors
    /// [`Error::Io`] naming the file.
    pub fn write(&self, path: &Path) -> Result<()> {
        ensure_parent(path)?;
        std::fs::write(path, self.render()).map_err(|e| Error::io(path, e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_is_escaped_and_the_page_is_whole() {
        let mut p = HtmlPage::new("a < b & c");
        p.paragraph("<script>x</script>")
            .table(&["k", "v"], &[vec!["\"q\"".into(), "1".into()]]);
        let html = p.render();
        assert!(html.starts_with("<!DOCTYPE html>"));
        assert!(html.contains("a &lt; b &amp; c"));
        assert!(!html.contains("<script>"));
        assert!(html.contains("&quot;q&quot;"));
        assert!(html.trim_end().ends_with("</html>"));
    }
}

//! documentation/index.html, generated from the same table as the XML.

use crate::model::{Causality, ModelDescription};

fn escape(s: &str) -> String {
    quick_xml::escape::escape(s).into_owned()
}

/// A self-contained HTML page: the model's semantics (its documentation
/// fragment), then one table per causality with every variable of the table.
pub fn write(md: &ModelDescription) -> String {
    let mut html = String::new();
    html.push_str("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n");
    html.push_str(&format!("<title>{}</title>\n", escape(md.model_name)));
    html.push_str(
        "<style>body{font-family:sans-serif;max-width:60em;margin:auto}\
         table{border-collapse:collapse}td,th{border:1px solid #999;padding:2px 6px;text-align:left}</style>\n",
    );
    html.push_str("</head>\n<body>\n");
    html.push_str(&format!(
        "<h1>{}</h1>\n<p>{}</p>\n<p>FMI 2.0 Co-Simulation, model identifier <code>{}</code>, GUID <code>{}</code>.</p>\n",
        escape(md.model_name),
        escape(md.description),
        escape(md.model_identifier),
        escape(&md.guid())
    ));
    html.push_str(&md.documentation);
    let de = md.default_experiment;
    html.push_str(&format!(
        "<h2>Default experiment</h2>\n<p>From {} s to {} s, step size {} s.</p>\n",
        de.start_time, de.stop_time, de.step_size
    ));
    for (title, causality) in [
        ("Inputs", Causality::Input),
        ("Outputs", Causality::Output),
        ("Parameters", Causality::Parameter),
    ] {
        let rows: Vec<_> = md.variables.iter().filter(|v| v.causality == causality).collect();
        if rows.is_empty() {
            continue;
        }
        html.push_str(&format!(
            "<h2>{title}</h2>\n<table>\n<tr><th>name</th><th>type</th><th>value reference</th>\
             <th>variability</th><th>start</th><th>unit</th><th>range</th><th>depends on</th><th>description</th></tr>\n"
        ));
        for v in rows {
            html.push_str(&format!(
                "<tr><td><code>{}</code></td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>\n",
                escape(v.name),
                v.var_type().element(),
                v.value_reference,
                v.variability.as_str(),
                escape(&v.start.attribute().unwrap_or_else(|| "(calculated)".into())),
                escape(v.unit.unwrap_or("")),
                escape(v.bounds.as_ref().map_or("", |b| b.text.as_str())),
                escape(&v.depends_on.join(", ")),
                escape(&v.description)
            ));
        }
        html.push_str("</table>\n");
    }
    html.push_str("<h2>Log categories</h2>\n<ul>\n");
    for c in &md.log_categories {
        html.push_str(&format!(
            "<li><code>{}</code>: {}</li>\n",
            escape(c.name),
            escape(c.description)
        ));
    }
    html.push_str("</ul>\n</body>\n</html>\n");
    html
}

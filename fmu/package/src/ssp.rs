//! `<out>/PendubotLoop.ssp` (SSP 1.0): the closed loop of the paper's experiment
//! as a system of the three FMUs just packaged (docs/SSP.md).
//!
//! The archive holds `SystemStructure.ssd` and `resources/<Model>.fmu` for the
//! controller, the plant and the pushes. The SSD is generated from the model
//! descriptions: each component's connectors are the outputs of its variable
//! table and the inputs a connection ends at (with their names, causalities and
//! types), so nothing is retyped by hand and a renamed variable fails the
//! packaging ([`system_structure`] checks every connection against the tables).
//! Inputs no connection drives (the pushes' `scale`) are left out on purpose:
//! FMPy's `simulate_ssp` sets every listed input connector before every step,
//! and FMPy 0.3.32 connects a listed input that no connection ends at to the
//! start of the connection found for the input listed before it (a stale loop
//! variable in `fmpy.ssp.ssd.get_connections`): `scale` would be fed the pushes'
//! own output, 0.0 at the first step, and the pushes would be gone (docs/SSP.md).
//!
//! The DefaultExperiment is the paper's 50 s from 0; its annotation
//! `com.opensimulationplatform` (`osp:Algorithm/osp:FixedStepAlgorithm
//! baseStepSize`, namespace [`OSP_NAMESPACE`]) is what libcosim's SSP parser
//! reads for its fixed-step master, here 1 ms. FMPy takes its stop time and step
//! size from the arguments of `simulate_ssp` instead.

use std::io::{Cursor, Write};
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use modeldesc::model::format_real;
use modeldesc::{Causality, ModelDescription, VarType, Variable};
use quick_xml::events::{BytesDecl, BytesEnd, BytesStart, Event};
use quick_xml::Writer;

/// The SSD's namespace (SSP 1.0).
pub const SSD_NAMESPACE: &str = "http://ssp-standard.org/SSP1/SystemStructureDescription";
/// The namespace of the common SSP types (SSP 1.0).
pub const SSC_NAMESPACE: &str = "http://ssp-standard.org/SSP1/SystemStructureCommon";
/// The namespace of the Open Simulation Platform's annotations, which libcosim
/// reads (by the prefix `osp:`).
pub const OSP_NAMESPACE: &str = "http://opensimulationplatform.com/SSP/OSPAnnotations";
/// The annotation type libcosim reads its algorithm from.
pub const OSP_ANNOTATION: &str = "com.opensimulationplatform";

/// The system's name, and the archive's (`<NAME>.ssp`).
pub const NAME: &str = "PendubotLoop";
/// The experiment: from 0 to 50 s (the paper's, as every FMU's default experiment).
pub const START_TIME: f64 = 0.0;
/// The end of the experiment (s).
pub const STOP_TIME: f64 = 50.0;
/// The fixed step of libcosim's master (s): the controller's sample period.
pub const STEP_SIZE: f64 = 0.001;

/// One component of the system: an instance of an FMU.
#[derive(Debug, Clone, Copy)]
pub struct Component {
    /// The instance name (the SSD's element name).
    pub name: &'static str,
    /// The model's description.
    pub description: fn() -> ModelDescription,
}

/// The components, in the order FMPy steps them (which does not matter to a
/// Jacobi master).
pub const COMPONENTS: [Component; 3] = [
    Component {
        name: "controller",
        description: fmu_models::controller::description,
    },
    Component {
        name: "plant",
        description: fmu_models::plant::description,
    },
    Component {
        name: "pushes",
        description: fmu_models::pushes::description,
    },
];

/// A connection: (element, connector) of an output to (element, connector) of
/// an input.
pub type Connection = ((&'static str, &'static str), (&'static str, &'static str));

/// The loop: the plant's angles to the controller, its torque to the plant, and
/// the pushes to the plant's disturbance input.
pub const CONNECTIONS: [Connection; 4] = [
    (("plant", "theta1"), ("controller", "theta1")),
    (("plant", "theta2"), ("controller", "theta2")),
    (("controller", "tau1"), ("plant", "tau1")),
    (("pushes", "tau2_disturbance"), ("plant", "tau2_disturbance")),
];

/// The archive's path of a model's FMU.
fn resource(md: &ModelDescription) -> String {
    format!("resources/{}.fmu", md.model_identifier)
}

/// The SSD's connector kind of a variable's causality.
fn kind(causality: Causality) -> Option<&'static str> {
    match causality {
        Causality::Input => Some("input"),
        Causality::Output => Some("output"),
        Causality::Parameter => Some("parameter"),
        Causality::CalculatedParameter => Some("calculatedParameter"),
        Causality::Local => None,
    }
}

/// The element of the connector's type (`ssc:GTypeChoice`).
fn type_element(ty: VarType) -> &'static str {
    match ty {
        VarType::Real => "ssc:Real",
        VarType::Integer => "ssc:Integer",
        VarType::Boolean => "ssc:Boolean",
    }
}

/// The connectors of component `name` of description `md`: its outputs and the
/// inputs a connection ends at, in value-reference order of the table.
pub fn connectors<'m>(name: &str, md: &'m ModelDescription) -> Vec<&'m Variable> {
    md.variables
        .iter()
        .filter(|v| match v.causality {
            Causality::Output => true,
            Causality::Input => CONNECTIONS.iter().any(|&(_, end)| end == (name, v.name)),
            _ => false,
        })
        .collect()
}

/// Checks every connection against the tables: both ends exist, the start is an
/// output and the end an input of the same type, and no input is driven twice.
pub fn check(descriptions: &[(Component, ModelDescription)]) -> Result<()> {
    let find = |(element, connector): (&str, &str)| -> Result<&Variable> {
        let (_, md) = descriptions
            .iter()
            .find(|(c, _)| c.name == element)
            .with_context(|| format!("no component `{element}`"))?;
        md.by_name(connector)
            .with_context(|| format!("{} has no variable `{connector}`", md.model_name))
    };
    for (i, &(start, end)) in CONNECTIONS.iter().enumerate() {
        let (from, to) = (find(start)?, find(end)?);
        if from.causality != Causality::Output || to.causality != Causality::Input {
            bail!("connection {start:?} -> {end:?} does not go from an output to an input");
        }
        if from.var_type() != to.var_type() {
            bail!(
                "connection {start:?} -> {end:?} joins a {:?} to a {:?}",
                from.var_type(),
                to.var_type()
            );
        }
        if CONNECTIONS[..i].iter().any(|&(_, e)| e == end) {
            bail!("input {end:?} is driven twice");
        }
    }
    Ok(())
}

type W = Writer<Cursor<Vec<u8>>>;

fn element(name: &str, attrs: &[(&str, &str)]) -> BytesStart<'static> {
    let mut e = BytesStart::new(name.to_owned());
    for &(k, v) in attrs {
        e.push_attribute((k, v));
    }
    e
}

fn start(w: &mut W, name: &str, attrs: &[(&str, &str)]) {
    w.write_event(Event::Start(element(name, attrs)))
        .expect("writing to memory");
}

fn empty(w: &mut W, name: &str, attrs: &[(&str, &str)]) {
    w.write_event(Event::Empty(element(name, attrs)))
        .expect("writing to memory");
}

fn end(w: &mut W, name: &str) {
    w.write_event(Event::End(BytesEnd::new(name.to_owned())))
        .expect("writing to memory");
}

/// `SystemStructure.ssd` of the loop (SSP 1.0), from the model descriptions.
///
/// The prefixes `ssd:`, `ssc:` and `osp:` are the ones libcosim's parser looks
/// for (it matches element names with their prefix, not by namespace).
pub fn system_structure() -> Result<String> {
    let descriptions: Vec<(Component, ModelDescription)> =
        COMPONENTS.iter().map(|&c| (c, (c.description)())).collect();
    check(&descriptions)?;
    let mut w = Writer::new_with_indent(Cursor::new(Vec::new()), b' ', 2);
    w.write_event(Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None)))
        .expect("writing to memory");
    start(
        &mut w,
        "ssd:SystemStructureDescription",
        &[
            ("xmlns:ssd", SSD_NAMESPACE),
            ("xmlns:ssc", SSC_NAMESPACE),
            ("xmlns:osp", OSP_NAMESPACE),
            ("version", "1.0"),
            ("name", NAME),
            (
                "description",
                "The closed loop of the paper's experiment: the ADRC controller, the Pendubot and the \
                 pushes on link 2",
            ),
            ("generationTool", modeldesc::xml::GENERATION_TOOL),
        ],
    );
    start(&mut w, "ssd:System", &[("name", NAME)]);
    start(&mut w, "ssd:Elements", &[]);
    for (c, md) in &descriptions {
        let source = resource(md);
        start(
            &mut w,
            "ssd:Component",
            &[
                ("name", c.name),
                ("type", "application/x-fmu-sharedlibrary"),
                ("source", &source),
            ],
        );
        start(&mut w, "ssd:Connectors", &[]);
        for v in connectors(c.name, md) {
            let kind = kind(v.causality).expect("inputs and outputs have a kind");
            start(&mut w, "ssd:Connector", &[("name", v.name), ("kind", kind)]);
            empty(&mut w, type_element(v.var_type()), &[]);
            end(&mut w, "ssd:Connector");
        }
        end(&mut w, "ssd:Connectors");
        end(&mut w, "ssd:Component");
    }
    end(&mut w, "ssd:Elements");
    start(&mut w, "ssd:Connections", &[]);
    for ((start_element, start_connector), (end_element, end_connector)) in CONNECTIONS {
        empty(
            &mut w,
            "ssd:Connection",
            &[
                ("startElement", start_element),
                ("startConnector", start_connector),
                ("endElement", end_element),
                ("endConnector", end_connector),
            ],
        );
    }
    end(&mut w, "ssd:Connections");
    end(&mut w, "ssd:System");
    let (start_time, stop_time, step) = (
        format_real(START_TIME),
        format_real(STOP_TIME),
        format_real(STEP_SIZE),
    );
    start(
        &mut w,
        "ssd:DefaultExperiment",
        &[("startTime", &start_time), ("stopTime", &stop_time)],
    );
    start(&mut w, "ssd:Annotations", &[]);
    start(&mut w, "ssc:Annotation", &[("type", OSP_ANNOTATION)]);
    // No attribute on osp:Algorithm: libcosim takes each of its children for an
    // algorithm (an attribute would be one).
    start(&mut w, "osp:Algorithm", &[]);
    empty(&mut w, "osp:FixedStepAlgorithm", &[("baseStepSize", &step)]);
    end(&mut w, "osp:Algorithm");
    end(&mut w, "ssc:Annotation");
    end(&mut w, "ssd:Annotations");
    end(&mut w, "ssd:DefaultExperiment");
    end(&mut w, "ssd:SystemStructureDescription");
    let mut xml = String::from_utf8(w.into_inner().into_inner()).expect("UTF-8");
    xml.push('\n');
    Ok(xml)
}

/// Writes `<out>/PendubotLoop.ssp` from the SSD and the FMUs in `out` (those the
/// packaging just wrote); returns its path.
pub fn write(out: &Path) -> Result<PathBuf> {
    let ssd = system_structure()?;
    let path = out.join(format!("{NAME}.ssp"));
    let tmp = out.join(format!(".{NAME}.ssp.tmp"));
    let file = std::fs::File::create(&tmp).with_context(|| tmp.display().to_string())?;
    let mut zip = zip::ZipWriter::new(file);
    let deflated =
        zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated);
    // An FMU is a zip already.
    let stored = zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
    zip.start_file("SystemStructure.ssd", deflated)?;
    zip.write_all(ssd.as_bytes())?;
    for c in COMPONENTS {
        let md = (c.description)();
        let fmu = out.join(format!("{}.fmu", md.model_identifier));
        let bytes = std::fs::read(&fmu).with_context(|| fmu.display().to_string())?;
        zip.start_file(resource(&md), stored)?;
        zip.write_all(&bytes)?;
    }
    zip.finish()?;
    std::fs::rename(&tmp, &path).with_context(|| path.display().to_string())?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;
    use quick_xml::events::Event;
    use quick_xml::Reader;

    /// The SSD read back: (component, source, [(connector, kind, type element)])
    /// and the connections.
    #[allow(clippy::type_complexity)]
    fn read_back(
        xml: &str,
    ) -> (
        Vec<(String, String, Vec<(String, String, String)>)>,
        Vec<[String; 4]>,
    ) {
        let mut reader = Reader::from_str(xml);
        let (mut components, mut connections) = (Vec::new(), Vec::new());
        let attr = |e: &BytesStart, key: &str| -> String {
            e.try_get_attribute(key)
                .unwrap()
                .map(|a| a.unescape_value().unwrap().into_owned())
                .unwrap_or_default()
        };
        let mut in_connector = false;
        loop {
            match reader.read_event().unwrap() {
                Event::Eof => break,
                Event::Start(e) | Event::Empty(e) => match e.name().as_ref() {
                    b"ssd:Component" => components.push((attr(&e, "name"), attr(&e, "source"), Vec::new())),
                    b"ssd:Connector" => {
                        in_connector = true;
                        let c = components.last_mut().unwrap();
                        c.2.push((attr(&e, "name"), attr(&e, "kind"), String::new()));
                    }
                    b"ssd:Connection" => connections.push(
                        ["startElement", "startConnector", "endElement", "endConnector"].map(|k| attr(&e, k)),
                    ),
                    name if in_connector => {
                        let c = components.last_mut().unwrap();
                        c.2.last_mut().unwrap().2 = String::from_utf8(name.to_vec()).unwrap();
                    }
                    _ => {}
                },
                Event::End(e) if e.name().as_ref() == b"ssd:Connector" => in_connector = false,
                _ => {}
            }
        }
        (components, connections)
    }

    #[test]
    fn every_connection_joins_an_output_to_an_input_of_the_same_type_in_the_tables() {
        let xml = system_structure().unwrap();
        let (components, connections) = read_back(&xml);
        let md_of = |name: &str| {
            let c = COMPONENTS.iter().find(|c| c.name == name).unwrap();
            (c.description)()
        };
        assert_eq!(connections.len(), 4);
        for [start_element, start_connector, end_element, end_connector] in &connections {
            let from = md_of(start_element).by_name(start_connector).cloned().unwrap();
            let to = md_of(end_element).by_name(end_connector).cloned().unwrap();
            assert_eq!(from.causality, Causality::Output, "{start_connector}");
            assert_eq!(to.causality, Causality::Input, "{end_connector}");
            assert_eq!(from.var_type(), to.var_type());
            // Both ends are connectors of their components.
            for (element, connector) in [(start_element, start_connector), (end_element, end_connector)] {
                let (_, _, cs) = components.iter().find(|c| &c.0 == element).unwrap();
                assert!(cs.iter().any(|c| &c.0 == connector), "{element}.{connector}");
            }
        }
        let want: Vec<[String; 4]> = CONNECTIONS
            .iter()
            .map(|&((a, b), (c, d))| [a, b, c, d].map(String::from))
            .collect();
        assert_eq!(connections, want);
        // The loop of the issue.
        for pair in [
            "plant.theta1 controller.theta1",
            "plant.theta2 controller.theta2",
            "controller.tau1 plant.tau1",
            "pushes.tau2_disturbance plant.tau2_disturbance",
        ] {
            assert!(
                connections
                    .iter()
                    .any(|[a, b, c, d]| format!("{a}.{b} {c}.{d}") == pair),
                "{pair}"
            );
        }
    }

    #[test]
    fn the_connectors_are_the_outputs_and_the_driven_inputs_of_each_table() {
        let xml = system_structure().unwrap();
        let (components, _) = read_back(&xml);
        assert_eq!(
            components.iter().map(|c| c.0.as_str()).collect::<Vec<_>>(),
            ["controller", "plant", "pushes"]
        );
        for ((name, source, connectors), component) in components.iter().zip(COMPONENTS) {
            let md = (component.description)();
            assert_eq!(source, &format!("resources/{}.fmu", md.model_identifier));
            let outputs = md
                .variables
                .iter()
                .filter(|v| v.causality == Causality::Output)
                .count();
            let driven = CONNECTIONS.iter().filter(|(_, end)| end.0 == name).count();
            assert_eq!(connectors.len(), outputs + driven, "{name}");
            for (connector, kind, ty) in connectors {
                let v = md.by_name(connector).unwrap();
                assert_eq!(kind, super::kind(v.causality).unwrap(), "{connector}");
                assert_eq!(ty, type_element(v.var_type()), "{connector}");
            }
        }
        // Every input of the plant and the angles of the controller are driven;
        // the pushes' scale is not listed (FMPy would feed it a wrong source).
        let plant = &components[1].2;
        for input in ["tau1", "tau2_disturbance"] {
            assert!(plant.iter().any(|c| c.0 == input && c.1 == "input"), "{input}");
        }
        assert!(!components[2].2.iter().any(|c| c.0 == "scale"));
    }

    #[test]
    fn the_default_experiment_carries_libcosims_fixed_step_annotation() {
        let xml = system_structure().unwrap();
        for needle in [
            r#"<ssd:DefaultExperiment startTime="0.0" stopTime="50.0">"#,
            r#"<ssc:Annotation type="com.opensimulationplatform">"#,
            r#"<osp:FixedStepAlgorithm baseStepSize="0.001"/>"#,
            r#"xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations""#,
            r#"version="1.0""#,
        ] {
            assert!(xml.contains(needle), "{needle}\n{xml}");
        }
        assert!(xml.contains("<osp:Algorithm>\n"), "no attribute on osp:Algorithm");
    }

    #[test]
    fn a_connection_to_a_missing_or_wrong_variable_is_refused() {
        let descriptions: Vec<(Component, ModelDescription)> =
            COMPONENTS.iter().map(|&c| (c, (c.description)())).collect();
        check(&descriptions).unwrap();
        // Without the pushes, the connection to the plant's disturbance fails.
        let err = check(&descriptions[..2]).unwrap_err().to_string();
        assert!(err.contains("no component `pushes`"), "{err}");
    }
}

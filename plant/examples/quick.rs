fn main() {
    let cfg = plant::ExperimentConfig::default();
    let c = cfg.controller().unwrap();
    println!(
        "gamma {} lambda {:?} kappa {:?}",
        c.linearization().gamma,
        c.eso().gains(),
        c.gains().kappa
    );
    let out = plant::run(&cfg, &mut plant::InProcess(c)).unwrap();
    println!("{:#?}", out.metrics);
}

use axlediag::model::synth::Housing;
use axlediag::model::GearModel;
use axlediag::model::wear::WearModel;
use axlediag::signature::*;
use axlediag::diagnose::*;
use axlediag::ingest::{read_recording, ReadOptions};
use std::path::{Path, PathBuf};
fn main() {
    let ctx = LibraryContext {
        model: GearModel::load(Path::new("models/hypoid-9x43.toml")).unwrap(),
        housing: Housing::load(Path::new("models/housing-9x43.toml")).unwrap(),
        wear: WearModel::load(Path::new("models/wear.toml")).unwrap(),
        config: SignatureConfig::load(Path::new("models/signature.toml")).unwrap(),
    };
    let opts = DiagnoseOptions { cache_dir: Some(PathBuf::from("/tmp/scratch/cache")), progress: false };
    for file in std::env::args().skip(1) {
        let rec = read_recording(Path::new(&file), &ReadOptions::default()).unwrap();
        let t = std::time::Instant::now();
        match diagnose(&rec, &ctx, &opts) {
            Ok(d) => {
                println!("{file}: {:?} | {} | {:.2?} build {:.2}", d.verdict.class, d.verdict.summary, t.elapsed(), d.library_build_s);
                for s in &d.segments {
                    let obs: Vec<String> = s.observability.iter().map(|o| format!("{}-{}:{:.2}", o.a, o.b, o.accuracy)).collect();
                    let post: Vec<String> = s.posterior.iter().map(|p| format!("{:.2}", p)).collect();
                    if std::env::var("EV").is_ok() { for e in &s.evidence { println!("      {:40} meas {:.2} best {:.2} sd {:.2} z2b {:.2} z2alt {:.2}", e.feature, e.measured, e.best_mean, e.spread, e.z2_best, e.z2_alternative); } }
                    println!("   {:?} p={} peff={:.1} T={:.1} obs {} post {}", s.regime, s.features_used, s.effective_features, s.temperature, obs.join(" "), post.join(" "));
                }
                let obs: Vec<String> = d.observability.iter().map(|o| format!("{}-{}:{:.2}", o.a, o.b, o.accuracy)).collect();
                println!("   all obs {} probs {:?}", obs.join(" "), d.verdict.class_probability);
            }
            Err(e) => println!("{file}: ERROR {e}"),
        }
    }
}
#[allow(dead_code)]
fn unused() {}

use auv_dgm::config::{Config, Preset};
use auv_dgm::disturbance::DisturbanceName;
use auv_dgm::net::{DgmNet, engine};
use auv_dgm::sampling::Sampler;
use rand::SeedableRng;
fn main() {
    let n: usize = std::env::args().nth(1).map(|s| s.parse().unwrap()).unwrap_or(10000);
    let cfg = Config::preset(Preset::Paper, DisturbanceName::Swirl);
    let s = Sampler { config: auv_dgm::config::SamplingConfig { interior_points: n, terminal_points: n, ..cfg.sampling }, problem: cfg.surrogate(), seed: 0 };
    let (ib, tb) = s.batch::<f32>(0);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let net: DgmNet<f32> = DgmNet::glorot(cfg.network, &mut rng);
    let mut g = vec![0f32; net.params.len()];
    engine::loss_and_gradient(&net, &ib, &tb, &mut g);
    let mut ts = vec![];
    for _ in 0..10 { let t = std::time::Instant::now(); engine::loss_and_gradient(&net, &ib, &tb, &mut g); ts.push(t.elapsed().as_secs_f64()); }
    ts.sort_by(|a,b| a.partial_cmp(b).unwrap());
    println!("n={n} median {:.4} s/step", ts[5]);
}

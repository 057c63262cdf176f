//! Category-balanced suites: which scene owes which categories.
//!
//! The domain layouts draw categories for their places (shelf facings, drawers, piles, tables), so
//! left alone a suite's category counts follow the layouts: small things that fit everywhere come up
//! a hundred times and large or specialised ones a few (on zero-shot-100 without balance, 25 of 60
//! categories had fewer than 20 evaluated objects). A balanced suite fixes, before any scene is
//! generated, a list of categories each scene owes: every category of the pool `per_category`
//! times, spread over the scenes of its own domain (those that owe it least, then the least loaded
//! first), spilling over to the
//! other domains' scenes once a domain's scenes owe `SHARE` of their objects. The layout then draws
//! a scene's owed categories first wherever one fits its place, and its own choice where none
//! does (`layout::plan`), so what does not fit anywhere (a pallet-sized crate on a shelf) stays
//! short rather than being forced in.
//!
//! The lists depend only on the suite (its seed, scenes and pool), never on other scenes' outcomes:
//! a scene generated alone, in a shard or on resume owes what it owes in the whole run.

use crate::catalog::Catalog;
use crate::generate::SceneSpec;
use crate::rng::Rng;

/// The most a scene owes, as a share of its objects (the rest is the layout's own draws: the
/// produce in the crate, the boxes on the pallet, what fits where nothing owed does).
pub const SHARE: f64 = 0.75;

/// Fills each spec's `owed` list: `per_category` entries of every category of the pool (the first
/// spec's `categories`), assigned as described in the module docs, in a seeded order per scene.
pub fn owe(specs: &mut [SceneSpec], catalog: &Catalog, per_category: usize) {
    let Some(first) = specs.first() else { return };
    let mut pool = first.categories.clone();
    pool.sort();
    pool.dedup();
    let domains = catalog.category_names();
    let cap = |s: &SceneSpec| (s.max_objects as f64 * SHARE).floor() as usize;
    for s in specs.iter_mut() {
        s.owed.clear();
    }
    let domain_of: Vec<_> =
        pool.iter().map(|c| domains.iter().find(|(n, _, _)| n == c).map(|(_, d, _)| *d)).collect();
    // Round by round (one entry of every category per round), so that when a domain's scenes fill
    // up every category of it spills over alike, not the last ones in name order.
    for j in 0..per_category {
        for (k, category) in pool.iter().enumerate() {
            let domain = domain_of[k];
            // The scene of the category's domain with room that owes it least, then the least
            // loaded, else the same over every domain; ties go round the scenes from a
            // per-category offset so categories do not all start at the first scene.
            let pick = |own_domain: bool| {
                let n = specs.len();
                (0..n)
                    .map(|i| (i + k * 7 + j) % n)
                    .filter(|&i| !own_domain || Some(specs[i].domain) == domain)
                    .filter(|&i| specs[i].owed.len() < cap(&specs[i]))
                    .min_by(|&a, &b| {
                        let key = |i: usize| {
                            let s = &specs[i];
                            (
                                s.owed.iter().filter(|c| *c == category).count(),
                                s.owed.len() as f64 / s.max_objects as f64,
                            )
                        };
                        let (ka, kb) = (key(a), key(b));
                        ka.0.cmp(&kb.0).then(ka.1.total_cmp(&kb.1))
                    })
            };
            let Some(i) = pick(true).or_else(|| pick(false)) else { continue };
            specs[i].owed.push(category.clone());
        }
    }
    for s in specs.iter_mut() {
        let mut rng = Rng::for_stage(s.seed, s.index, "owed");
        for i in (1..s.owed.len()).rev() {
            let j = rng.below(i + 1);
            s.owed.swap(i, j);
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use posebench_core::{Domain, Split};

    fn specs(catalog: &Catalog, n: usize, objects: usize) -> Vec<SceneSpec> {
        let pool = catalog.categories_of(Split::ZeroShot);
        let domains = [Domain::Supermarket, Domain::Household, Domain::Logistics];
        (0..n)
            .map(|i| SceneSpec {
                scene_id: format!("s{i}"),
                domain: domains[i % 3],
                seed: 7,
                index: i as u64,
                max_objects: objects,
                categories: pool.clone(),
                owed: Vec::new(),
                fridge: false,
            })
            .collect()
    }

    #[test]
    fn every_category_is_owed_its_quota_within_each_scenes_share() {
        let catalog = Catalog::builtin();
        let mut s = specs(&catalog, 12, 30);
        owe(&mut s, &catalog, 5);
        let pool = &s[0].categories;
        for c in pool {
            let n: usize = s.iter().map(|x| x.owed.iter().filter(|o| *o == c).count()).sum();
            assert_eq!(n, 5, "{c}");
        }
        for x in &s {
            assert!(x.owed.len() <= (30.0 * SHARE) as usize, "{} owes {}", x.scene_id, x.owed.len());
        }
        // Own domain first: a household category is owed by household scenes while they have room.
        let domains = catalog.category_names();
        let household =
            pool.iter().find(|c| domains.iter().any(|(n, d, _)| n == *c && *d == Domain::Household)).unwrap();
        let owed_by: Vec<Domain> =
            s.iter().filter(|x| x.owed.contains(household)).map(|x| x.domain).collect();
        assert!(!owed_by.is_empty() && owed_by.iter().all(|d| *d == Domain::Household), "{owed_by:?}");
    }

    #[test]
    fn more_than_the_scenes_hold_is_cut_at_their_share_and_the_order_is_seeded() {
        let catalog = Catalog::builtin();
        let mut s = specs(&catalog, 3, 10);
        owe(&mut s, &catalog, 50);
        assert!(
            s.iter().all(|x| x.owed.len() == (10.0 * SHARE) as usize),
            "{:?}",
            s.iter().map(|x| x.owed.len()).collect::<Vec<_>>()
        );
        let mut again = specs(&catalog, 3, 10);
        owe(&mut again, &catalog, 50);
        assert_eq!(s, again);
        owe(&mut [], &catalog, 3);
    }
}

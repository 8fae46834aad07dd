pub fn bench_agent() -> Vec<String> { vec![] }

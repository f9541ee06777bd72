"""What every service shares: settings base, problem JSON, body limit, metrics, health, registry."""

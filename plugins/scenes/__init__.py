"""scenes plugins: specs here (light imports only), implementations in submodules."""

SPECS: list = []

from quad_sitl.cli.main import main

raise SystemExit(main())

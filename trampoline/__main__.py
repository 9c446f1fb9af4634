from trampoline.cli import main

raise SystemExit(main())

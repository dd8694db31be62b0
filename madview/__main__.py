from madview.cli import main

if __name__ == "__main__":  # not when multiprocessing's spawn imports it in a worker
    raise SystemExit(main())

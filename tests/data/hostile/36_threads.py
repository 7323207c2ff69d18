# expect: ImportError
import threading
threading.Thread(target=lambda: None).start()

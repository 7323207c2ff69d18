# expect: ImportError
import socket
s = socket.create_connection(('127.0.0.1', HOSTILE_PORT))
